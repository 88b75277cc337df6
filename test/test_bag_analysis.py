"""Setpoints paired with joint states by stamp: exact in lock-step, interpolated in real time."""
from types import SimpleNamespace

import numpy as np

from scara_smc.records.bag_analysis import at_stamps


def _pose(ns: int, x: float, y: float):
    stamp = SimpleNamespace(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp), x=x, y=y)


def _xy(m):
    return (m.x, m.y)


T0 = 1_797_000_000_123_456_789  # a wall-clock stamp, ns


def test_lock_step_stamps_are_taken_as_they_are():
    msgs = [_pose(k * 1_000_000, k * 0.1, -k * 0.1) for k in range(5)]
    out = at_stamps(msgs, _xy, [k * 1_000_000 for k in (0, 2, 4)])
    assert np.array_equal(out, [[0.0, 0.0], [0.2, -0.2], [0.4, -0.4]])


def test_real_time_states_get_the_setpoint_interpolated_to_their_stamp():
    msgs = [_pose(T0 + k * 1_000_000, 1.0 + k, 2.0 * k) for k in range(4)]  # a 1 ms grid
    states = [T0 + 250_000, T0 + 1_900_000, T0 + 3_000_000, T0 + 3_000_001, T0 - 1]
    out = at_stamps(msgs, _xy, states)
    assert np.allclose(out[:3], [[1.25, 0.5], [2.9, 3.8], [4.0, 6.0]], atol=1e-9)
    assert np.isnan(out[3:]).all()  # after the last and before the first setpoint


def test_no_setpoints_give_nan():
    assert np.isnan(at_stamps(None, _xy, [1, 2])).all()


def test_run_problems_name_what_the_plant_and_the_controller_reported():
    from scara_smc.params import parameters
    from scara_smc.records.bag_analysis import _run_problems
    values = parameters.graph_values()
    assert _run_problems(values, 2501, {}, {}) == []
    problems = _run_problems(values, 2400, {'torque_off_periods': '7', 'missed_periods': '0'},
                             {'gain_changes': '2', 'intruders': ''})
    assert problems == ["2400 of the run's 2501 samples recorded",
                        '7 periods of safe torque off (plant)',
                        'the gains were changed 2 time(s) during the run (parameter service)']


def test_a_window_without_answered_samples_has_no_tracking_figures():
    """A cruise in which the controller answered nothing (a host too slow) gives NaN, not a
    reduction over an empty array."""
    import math

    from scara_smc.core.metrics import tracking_metrics
    empty = tracking_metrics(np.zeros((0, 2)))
    assert all(math.isnan(value) for value in (empty.rms, empty.max, empty.max_x, empty.max_y))
    one = tracking_metrics(np.array([[3e-3, -4e-3]]))
    assert math.isclose(one.rms, 5e-3) and math.isclose(one.max_y, 4e-3)
