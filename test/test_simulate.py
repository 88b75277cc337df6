"""The ROS-free closed loop tracks the paper's line."""
import numpy as np
import pytest

from scara_smc.params import build, parameters
from scara_smc.params.node_parameters import typed
from scara_smc.sim.simulate import experiment_metrics, simulate


@pytest.fixture(scope='module')
def run():
    return simulate(parameters.graph_values())


def test_default_run_tracks_the_line(run):
    m = experiment_metrics(run)
    # reached with the defaults: RMS 1.40 mm, max 5.35 mm (whole run), RMS 0.94 mm in cruise
    assert m.tracking.rms < 2.5e-3
    assert m.tracking.max < 8e-3
    assert m.tracking_cruise.rms < 1.5e-3
    final_error = np.hypot(*run.error[-1])
    assert final_error < 0.5e-3


def test_run_covers_every_sample_and_respects_the_torque_limits(run):
    values = parameters.node_values('plant')
    line = build.path(typed('plant', values).path)
    assert len(run.t) == build.sample_count(values['period'], line.duration) + 1
    limits = np.array(values['torque_limits'])
    assert np.all(np.abs(run.applied_torque) <= limits)
    assert np.all(np.abs(run.qd).max(axis=0) > 0.5)  # both joints really move


def test_saturation_keeps_applied_torque_within_lower_limits():
    low = parameters.graph_values(overrides={'torque_limits': [8.0, 3.0]})
    result = simulate(low)
    assert np.all(np.abs(result.applied_torque) <= [8.0, 3.0])
    assert np.any(np.abs(result.torque[:, 0]) > 8.0)  # the law asked for more


def test_same_parameters_give_identical_runs(run):
    again = simulate(parameters.graph_values())
    assert np.array_equal(again.q, run.q) and np.array_equal(again.force, run.force)
