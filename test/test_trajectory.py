"""The straight-line reference with 1 - cos speed ramps."""
import math
import re

import numpy as np
import pytest

from scara_smc.core.trajectory import StraightLinePath, line_reach_problem, point_reach_problem
from scara_smc.params import build, parameters
from scara_smc.params.node_parameters import typed


@pytest.fixture(scope='module')
def path():
    return build.path(typed('trajectory', parameters.node_values('trajectory')).path)


def samples(path, dt=1e-4):
    t = np.arange(-0.1, path.duration + 0.1, dt)
    return t, [path.sample(ti) for ti in t]


def test_velocity_and_acceleration_are_continuous(path):
    t, s = samples(path)
    dt = t[1] - t[0]
    pos = np.array([x.position for x in s])
    vel = np.array([x.velocity for x in s])
    acc = np.array([x.acceleration for x in s])
    peak_acc = np.abs(acc).max()
    jerk_bound = peak_acc * math.pi / min(path.ramp_up_duration, path.ramp_down_duration)
    assert np.abs(np.diff(vel, axis=0)).max() <= peak_acc * dt * 1.01
    assert np.abs(np.diff(acc, axis=0)).max() <= jerk_bound * dt * 1.01
    # velocity is the derivative of position, acceleration that of velocity
    assert np.allclose(np.gradient(pos, dt, axis=0)[1:-1], vel[1:-1], atol=peak_acc * dt)
    assert np.allclose(np.gradient(vel, dt, axis=0)[1:-1], acc[1:-1], atol=jerk_bound * dt)


def test_starts_at_rest_with_zero_acceleration_and_ends_at_rest_on_the_end_point(path):
    first, last = path.sample(0.0), path.sample(path.duration)
    assert first.position == pytest.approx(path.start, abs=1e-15)
    assert first.velocity == (0.0, 0.0) and first.acceleration == (0.0, 0.0)
    assert path.sample(1e-6).acceleration == pytest.approx((0, 0), abs=1e-4)
    assert last.position == pytest.approx(path.end, abs=1e-12)
    assert last.velocity == (0.0, 0.0)
    end_of_motion = path.sample(path.motion_duration - 1e-9).position
    assert end_of_motion == pytest.approx(path.end, abs=1e-9)


def test_peak_speed_is_reached_in_cruise_and_never_exceeded(path):
    _, s = samples(path)
    speeds = np.array([math.hypot(*x.velocity) for x in s])
    assert speeds.max() == pytest.approx(path.peak_speed, rel=1e-9)
    cruise = path.sample(path.ramp_up_duration + path.cruise_duration / 2)
    assert math.hypot(*cruise.velocity) == pytest.approx(path.peak_speed, rel=1e-12)
    # the paper: "more than 40 cm/s"; the default path gives 0.608 m / 1.5 s
    assert path.peak_speed == pytest.approx(path.length / 1.5)
    assert path.peak_speed > 0.40


def test_path_stays_on_the_line(path):
    _, s = samples(path, dt=1e-3)
    d = np.subtract(path.end, path.start)
    for x in s:
        offset = np.subtract(x.position, path.start)
        assert abs(offset[0] * d[1] - offset[1] * d[0]) < 1e-12


@pytest.mark.parametrize('point, message', [
    ((0.59, 0.1), 'exceeds the reach'), ((0.0, 0.0), 'is inside'), ((0.08, 0.08), 'is inside')])
def test_points_outside_the_annulus_or_its_margin_are_named(point, message):
    assert re.search(message, point_reach_problem(point, 0.359, 0.24, 0.02))
    assert point_reach_problem((-0.3, 0.3), 0.359, 0.24, 0.02) is None


def test_a_line_through_the_folded_singularity_is_named():
    line = StraightLinePath((-0.3, 0.1), (0.3, 0.1), 0.5, 1.0, 0.5, 0.5)
    assert re.search('passes .* from the base',
                     line_reach_problem(line.start, line.end, 0.359, 0.24, 0.02))
    clear = StraightLinePath((-0.3, 0.3), (0.3, 0.3), 0.5, 1.0, 0.5, 0.5)
    assert line_reach_problem(clear.start, clear.end, 0.359, 0.24, 0.02) is None


def test_zero_ramp_is_rejected():
    with pytest.raises(ValueError, match='ramp_up_duration'):
        StraightLinePath((0.3, 0.0), (0.3, 0.2), 0.0, 1.0, 0.5, 0.5)
