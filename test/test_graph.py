"""The node graph in lock-step reproduces the ROS-free simulator sample by sample."""
import numpy as np
import pytest
from graph_support import SEPARATE, joint_arrays, parameter_file, run_experiment, xy

from scara_smc.nodes.messages import to_ns
from scara_smc.params import build, parameters
from scara_smc.params.node_parameters import typed
from scara_smc.sim.simulate import experiment_metrics, simulate

pytestmark = pytest.mark.usefixtures('ros_context')  # rclpy for the whole module


def expected(overrides=None):
    return simulate(parameters.graph_values(overrides=overrides))


def samples_of(result):
    return len(result.t)


def check_matches_simulate(messages, result, command_topic='joint_commands'):
    count = samples_of(result)
    states = messages['joint_states']
    assert len(states) == count
    stamps = np.array([to_ns(m.header.stamp) for m in states])
    period_ns = round(result.parameters['plant']['period'] * 1e9)
    assert np.array_equal(stamps, np.arange(count) * period_ns)
    assert np.allclose(joint_arrays(states, 'position'), result.q_measured, rtol=0, atol=1e-9)
    assert np.allclose(joint_arrays(states, 'velocity'), result.qd_measured, rtol=0, atol=1e-9)
    applied_before = np.vstack([[0.0, 0.0], result.applied_torque[:-1]])
    assert np.allclose(joint_arrays(states, 'effort'), applied_before, rtol=0, atol=1e-9)
    true = messages['plant/true_joint_states']
    assert np.allclose(joint_arrays(true, 'position'), result.q, rtol=0, atol=1e-9)
    commands = messages[command_topic]
    assert len(commands) == count
    field = 'effort' if command_topic == 'joint_commands' else 'data'
    assert np.allclose(joint_arrays(commands, field), result.torque, rtol=0, atol=1e-9)
    assert np.allclose(xy(messages['controller/force'], 'wrench.force'), result.force,
                       rtol=0, atol=1e-9)
    assert np.allclose(xy(messages['controller/sliding_surface'], 'vector'), result.sliding,
                       rtol=0, atol=1e-9)
    assert np.allclose(xy(messages['setpoint/pose'], 'pose.position'), result.x_desired,
                       rtol=0, atol=1e-12)


@pytest.fixture(scope='module')
def default_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('separate')
    params = parameter_file(tmp / 'params.yaml', plant={'autostart': False})
    result = expected()
    messages, codes = run_experiment(SEPARATE, params, tmp, samples_of(result))
    return messages, codes, result


def test_separate_processes_reproduce_simulate_sample_by_sample(default_run):
    messages, codes, result = default_run
    check_matches_simulate(messages, result)
    assert codes == {name: 0 for name in SEPARATE}


def test_separate_processes_track_the_line_within_the_torque_limits(default_run):
    messages, _, result = default_run
    true_q = joint_arrays(messages['plant/true_joint_states'], 'position')
    arm = build.arm_parameters(typed('plant', parameters.node_values('plant')).arm)
    from scara_smc.core.arm import forward_kinematics
    tip = np.array([forward_kinematics(arm, tuple(q)) for q in true_q])
    desired = xy(messages['setpoint/pose'], 'pose.position')
    error = np.hypot(*(desired - tip).T)
    assert np.sqrt(np.mean(error ** 2)) < 2.5e-3 and error.max() < 8e-3
    limits = parameters.node_values('plant')['torque_limits']
    assert np.all(np.abs(joint_arrays(messages['joint_states'], 'effort')) <= limits)
    assert experiment_metrics(result).tracking.max == pytest.approx(error.max(), rel=1e-6)


def test_composed_graph_gives_the_same_numbers(tmp_path, default_run):
    separate, _, result = default_run
    params = parameter_file(tmp_path / 'params.yaml', plant={'autostart': False})
    messages, codes = run_experiment(['composed'], params, tmp_path, samples_of(result))
    assert codes == {'composed': 0}
    for topic in ('joint_states', 'joint_commands', 'controller/force'):
        field = {'joint_states': 'position', 'joint_commands': 'effort'}.get(topic)
        if field:
            assert np.array_equal(joint_arrays(messages[topic], field),
                                  joint_arrays(separate[topic], field))
        else:
            assert np.array_equal(xy(messages[topic], 'wrench.force'),
                                  xy(separate[topic], 'wrench.force'))


def test_float64_multi_array_commands_drive_the_plant(tmp_path):
    result = expected()
    params = parameter_file(tmp_path / 'params.yaml', {'command_interface': 'float64_multi_array'},
                            plant={'autostart': False})
    messages, codes = run_experiment(['composed'], params, tmp_path, samples_of(result),
                                     command_interface='float64_multi_array')
    check_matches_simulate(messages, result, 'effort_controller/commands')
