"""Node behaviour: parameter errors, live gain changes, real-time mode, colcon install."""
import os
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from graph_support import (
    BIN,
    SEPARATE,
    GraphProcesses,
    parameter_file,
    real_time_observer_runner,
    runaway_text,
    xy,
)
from rcl_interfaces.msg import ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState

from scara_smc.core.arm import forward_kinematics
from scara_smc.experiment.graph_calls import GraphTimeout, ObserverRunner, wait_until
from scara_smc.experiment.observer import ExperimentObserver, start_experiment
from scara_smc.nodes.messages import to_ns, to_time
from scara_smc.nodes.qos import stream_qos
from scara_smc.nodes.streams import experiment_streams
from scara_smc.params import build, parameters
from scara_smc.params.node_parameters import typed

ROOT = Path(__file__).resolve().parent.parent


pytestmark = pytest.mark.usefixtures('ros_context')  # rclpy for the whole module


@pytest.mark.parametrize('executable, argument, name', [
    ('plant', 'period:=0.0', 'period'),
    ('plant', 'torque_limits:=[245.0]', 'torque_limits'),
    ('plant', 'encoder_counts_per_revolution:=-5', 'encoder_counts_per_revolution'),
    ('trajectory', 'path.end:=[0.6, 0.0]', 'path.end'),
    ('controller', 'control_law:=pid', 'control_law'),
    ('controller', 'chattering_free_smc.sliding_slope:=[100.0, nan]',
     'chattering_free_smc.sliding_slope'),
    ('controller', 'chattering_free_smc.update_gian:=[0.1, 0.1]',
     'chattering_free_smc.update_gian'),
    ('plant', 'coulomb_friction:=[1e-3, 1e-3]', 'period'),  # a double to rcl: accepted
])
def test_bad_parameter_stops_the_node_with_one_line_naming_it(executable, argument, name):
    if name == 'period':  # the value is good, the period is not: refused for that alone
        argument = [argument, '-p', 'period:=0.0']
    proc = subprocess.run([str(BIN / executable), '--ros-args', '-p', *(
        argument if isinstance(argument, list) else [argument])],
                          capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert f"parameter '{name}'" in lines[0]
    assert name in lines[0] and ('allowed' in lines[0] or 'must' in lines[0]
                                 or 'exceeds' in lines[0] or 'unknown' in lines[0])


class Probe(Node):
    """Feeds a controller one joint state at a time and reads back its force."""

    def __init__(self):
        super().__init__('controller_probe')
        qos = stream_qos('lock_step')
        self.states = self.create_publisher(JointState, 'joint_states', qos)
        self.poses = self.create_publisher(PoseStamped, 'setpoint/pose', qos)
        self.twists = self.create_publisher(TwistStamped, 'setpoint/twist', qos)
        self.forces = []
        self.create_subscription(WrenchStamped, 'controller/force', self.forces.append, qos)


def test_live_gain_change_takes_effect_and_out_of_bounds_is_refused(tmp_path):
    params = parameter_file(tmp_path / 'p.yaml', {  # the probe is plant and trajectory here
        'required_subscriber': '', 'graph_nodes': {'plant': 'controller_probe',
                                                   'trajectory': 'controller_probe'}})
    graph = GraphProcesses(['controller'], params, tmp_path)
    probe = Probe()
    client = AsyncParameterClient(probe, 'controller')
    runner = ObserverRunner([probe])
    try:
        wait_until(lambda: probe.states.get_subscription_count() >= 1
                   and probe.poses.get_subscription_count() >= 1
                   and probe.twists.get_subscription_count() >= 1
                   and len(probe.forces) == 0 and probe.count_publishers('controller/force'),
                   30.0, lambda: 'controller not connected', alive=graph.check_alive)
        time.sleep(0.3)
        arm = build.arm_parameters(typed('controller', parameters.node_values('controller')).arm)
        q = (1.7, 1.6)
        x = forward_kinematics(arm, q)
        for k in range(2):
            pose = PoseStamped()
            pose.header.stamp = to_time(k * 1_000_000)
            pose.header.frame_id = 'base_link'
            pose.pose.position.x, pose.pose.position.y = x[0] + 1e-3, x[1] - 1e-3
            twist = TwistStamped()
            twist.header = pose.header
            probe.poses.publish(pose)
            probe.twists.publish(twist)

        def step(k):
            probe.states.publish(JointState(header=pose.header.__class__(stamp=to_time(
                k * 1_000_000)), name=['base_joint', 'elbow_joint'], position=list(q),
                velocity=[0.0, 0.0], effort=[0.0, 0.0]))
            wait_until(lambda: len(probe.forces) > k, 10.0, lambda: f'no force for {k}')

        step(0)
        first = xy(probe.forces, 'wrench.force')[0]
        assert np.all(np.abs(first) > 0)

        future = client.set_parameters([Parameter('chattering_free_smc.update_gain',
                                                  value=[0.1, 0.13])])
        wait_until(future.done, 10.0, lambda: 'set_parameters unanswered')
        assert future.result().results[0].successful

        step(1)
        second = xy(probe.forces, 'wrench.force')[1]
        # same error, so sigma' = 0: F(1) - F(0) = Mn K' D sigma = 2 x (F(0) - 0)
        assert (second - first) / first == pytest.approx([2.0, 2.0], rel=1e-9)

        future = client.set_parameters([Parameter('chattering_free_smc.update_gain',
                                                  value=[0.1, -0.5])])
        wait_until(future.done, 10.0, lambda: 'set_parameters unanswered')
        result = future.result().results[0]
        assert not result.successful
        assert "parameter 'chattering_free_smc.update_gain'" in result.reason
        assert 'allowed' in result.reason
        future = client.set_parameters([Parameter('period', value=0.002)])
        wait_until(future.done, 10.0, lambda: 'set_parameters unanswered')
        assert not future.result().results[0].successful  # read-only

        future = client.get_parameters(['chattering_free_smc.update_gain'])
        wait_until(future.done, 10.0, lambda: 'get_parameters unanswered')
        value = future.result().values[0]
        assert value.type == ParameterType.PARAMETER_DOUBLE_ARRAY
        assert list(value.double_array_value) == [0.1, 0.13]
    finally:
        runner.stop()
        probe.destroy_node()
        assert graph.stop()['controller'] == 0


def parameter_values(client, names: list[str], timeout: float = 30.0) -> list:
    """The node's values of ``names`` through its parameter service, asked again every 5 s:
    the services of the previous test's node (gone, its endpoints not yet) may have taken
    the first request."""
    deadline = time.monotonic() + timeout
    while True:
        future = client.get_parameters(names)
        try:
            wait_until(future.done, 5.0, lambda: 'get_parameters unanswered')
            return future.result().values
        except GraphTimeout:
            if time.monotonic() > deadline:
                raise


@contextmanager
def controller_parameters(params_file, tmp_path, arguments: list[str]):
    """A controller started with ``arguments``, and a parameter client once its services
    are up; on leaving, the controller must stop cleanly (exit 0)."""
    graph = GraphProcesses(['controller'], params_file, tmp_path,
                           extra_args={'controller': arguments})
    probe = Probe()
    client = AsyncParameterClient(probe, 'controller')
    runner = ObserverRunner([probe])
    try:
        wait_until(lambda: client.services_are_ready(), 30.0, lambda: 'no parameter services',
                   alive=graph.check_alive)
        yield graph, client
    finally:
        runner.stop()
        probe.destroy_node()
        assert graph.stop()['controller'] == 0


def test_p_beats_the_installed_file_and_a_shadowed_p_is_named(tmp_path):
    """The usual ``--params-file <installed file> -p ...`` reaches the node; a ``-p`` that a
    node section overrides (ROS 2 gives node sections precedence) is warned about."""
    installed = parameters.share_path(parameters.DEFAULT_PARAMETER_FILE)
    own = parameter_file(tmp_path / 'own.yaml', controller={'scheduling': {'priority': 42}})
    with controller_parameters(installed, tmp_path, [
            '--params-file', str(own), '-p', 'chattering_free_smc.update_gain:=[0.2, 0.3]',
            '-p', 'scheduling.priority:=60']) as (graph, client):
        gain, priority = parameter_values(client, ['chattering_free_smc.update_gain',
                                                    'scheduling.priority'])
        assert list(gain.double_array_value) == [0.2, 0.3]
        assert priority.integer_value == 42
        wait_until(lambda: 'shadowed' in graph.log('controller'), 10.0,
                   lambda: graph.log('controller'))
        warnings = [line for line in graph.log('controller').splitlines()
                    if 'shadowed' in line]
        assert len(warnings) == 1, warnings  # update_gain is not shadowed
        assert 'scheduling.priority:=60' in warnings[0] and str(own) in warnings[0]


@pytest.mark.parametrize('p_first', [False, True], ids=['file then -p', '-p then file'])
def test_file_and_p_follow_rclpys_order_and_a_warning_only_when_p_loses(tmp_path, p_first):
    """As ``ros2 param dump`` writes it (a /controller section only): rclpy applies the
    sections in the order they first appear, so -p after the file wins and before it loses;
    the node warns exactly when it loses."""
    dump = tmp_path / 'dump.yaml'
    dump.write_text('/controller:\n  ros__parameters:\n    chattering_free_smc:\n'
                    '      update_gain: [0.2, 0.2]\n')
    p = ['-p', 'chattering_free_smc.update_gain:=[0.3, 0.3]']
    file = ['--params-file', str(dump)]
    # first on the command line, a file that names no section of the controller
    neutral = tmp_path / 'neutral.yaml'
    neutral.write_text('recorder:\n  ros__parameters:\n    time_mode: lock_step\n')
    with controller_parameters(neutral, tmp_path,
                               p + file if p_first else file + p) as (graph, client):
        gain = list(parameter_values(client, ['chattering_free_smc.update_gain'])[0]
                    .double_array_value)
        assert gain == ([0.2, 0.2] if p_first else [0.3, 0.3])
        wait_until(lambda: 'scheduling:' in graph.log('controller'), 10.0,
                   lambda: graph.log('controller'))  # its start-up lines are out
        assert ('shadowed' in graph.log('controller')) == p_first, graph.log('controller')


def test_real_time_mode_tracks_and_reports_loop_statistics(tmp_path):
    params = parameter_file(tmp_path / 'p.yaml', {'time_mode': 'real_time'},
                            plant={'autostart': False})
    values = parameters.node_values('plant', [params])
    line = build.path(typed('plant', values).path)
    samples = build.sample_count(values['period'], line.duration) + 1
    observer = ExperimentObserver(experiment_streams('joint_state', lock_step=False))
    runner = real_time_observer_runner(observer)
    graph = GraphProcesses(['composed'], params, tmp_path)
    try:
        start_experiment(observer, 30.0, 0.2, alive=graph.check_alive)
        wait_until(lambda: (observer.latest_status('plant: loop') or {}).get('_message')
                   == 'complete' or bool(runaway_text(observer)), 60.0,
                   lambda: f'not complete: {observer.counts}', alive=graph.check_alive)
    finally:
        codes = graph.stop()
        runner.stop()
    assert codes == {'composed': 0}
    # the plant announced sample 0's stamp ahead of it (start_lead_periods): the controller
    # held setpoint 0 when sample 0 came, and every state after it had its setpoint
    controller = observer.latest_status('controller: loop')
    assert controller and int(controller['no_setpoint']) == 0, controller
    if runaway := runaway_text(observer):  # a host too slow for the composed 1 ms loop
        assert 'demoted to SCHED_OTHER' in runaway
        assert observer.latest_status('plant: loop')['torque_off'] == 'True'
        observer.destroy_node()
        return
    stats = observer.latest_status('plant: loop')
    assert int(stats['sample']) == samples - 1  # the plant published every sample
    if int(stats['answered_in_time']) == 0:  # a host too slow for the composed 1 ms loop:
        # no command in time (none at all, or each for an older sample: late), said so
        assert float(stats.get('in_time_share', 0.0)) == 0.0
        assert (int(stats['torque_off_periods']) > 0 if int(stats['commands']) == 0
                else int(stats['late_commands']) == int(stats['commands']))
        observer.destroy_node()
        return
    # real_time streams are KEEP_LAST (a stalled reader must not block the loop): an observer
    # sharing the machine's two cores with the graph may miss samples; judge what arrived
    states = observer.messages['plant/true_joint_states']
    assert states and to_ns(states[-1].header.stamp) > to_ns(states[0].header.stamp)
    for key in ('latency_p50_us', 'latency_p99_us', 'period_mean_us', 'late_periods',
                'in_time_share'):
        assert key in stats
    assert 0.0 <= float(stats['in_time_share']) <= 1.0
    # the trajectory's t = 0 is the first state's stamp; compare the true tip with the path
    path = build.path(typed('plant', values).path)
    arm = build.arm_parameters(typed('plant', values).arm)
    origin = to_ns(states[0].header.stamp)
    error = []
    for msg in states:
        desired = path.sample((to_ns(msg.header.stamp) - origin) * 1e-9).position
        tip = forward_kinematics(arm, tuple(msg.position))
        error.append(np.hypot(desired[0] - tip[0], desired[1] - tip[1]))
    error = np.array(error)
    # how well real time tracks depends on how this shared machine keeps 1 kHz (measured by
    # bench/realtime.py, not asserted here): require only a loop that stays bounded
    assert error.max() < 0.1
    observer.destroy_node()


def test_remapped_setpoint_topics_start_and_complete(tmp_path):
    """Remaps given to every node: the plant counts the endpoints by their remapped names
    and says what it waits for."""
    params = parameter_file(tmp_path / 'p.yaml', {'required_subscriber': ''},
                            plant={'start_settle_time': 0.1})
    remaps = ['-r', 'setpoint/pose:=reference/pose', '-r', 'setpoint/twist:=reference/twist']
    graph = GraphProcesses(SEPARATE, params, tmp_path, {n: remaps for n in SEPARATE})
    try:
        deadline = time.monotonic() + 60
        while 'experiment complete' not in graph.log('plant'):
            graph.check_alive()
            assert time.monotonic() < deadline, graph.log('plant')
            time.sleep(0.1)
        for node in ('trajectory', 'controller'):  # each says where its setpoints go
            log = graph.log(node)
            assert '/reference/pose' in log and '/reference/twist' in log, log
    finally:
        codes = graph.stop(timeout=20)
        assert set(codes.values()) == {0}, (codes, {name: graph.log(name)[-3000:]
                                                    for name, code in codes.items() if code})


def test_a_renamed_node_takes_its_private_topics_along(tmp_path):
    params = parameter_file(tmp_path / 'p.yaml', {'required_subscriber': ''},
                            plant={'autostart': False})
    graph = GraphProcesses(SEPARATE, params, tmp_path, {'plant': ['-r', '__node:=arm'],
                                                        'controller': ['-r', '__node:=arm_ctl']})
    probe = Node('rename_probe')
    wanted = {'arm': {'/arm/true_joint_states', '/joint_states'},
              'arm_ctl': {'/arm_ctl/force', '/arm_ctl/sliding_surface',
                          '/arm_ctl/tracking_error', '/joint_commands'}}

    def published(node):
        try:
            return {n for n, _ in probe.get_publisher_names_and_types_by_node(node, '/')}
        except Exception:  # noqa: BLE001 (not discovered yet)
            return set()

    try:
        deadline = time.monotonic() + 30
        while not all(topics <= published(node) for node, topics in wanted.items()):
            assert time.monotonic() < deadline, {n: published(n) for n in wanted}
            rclpy.spin_once(probe, timeout_sec=0.1)
        assert not any(t.startswith(('/plant/', '/controller/'))
                       for node in wanted for t in published(node))
    finally:
        probe.destroy_node()
        graph.stop(timeout=20)


def test_colcon_build_installs_executables_that_start(tmp_path):
    colcon = Path(sys.executable).parent / 'colcon'
    build_run = subprocess.run(
        [str(colcon), '--log-base', str(tmp_path / 'log'), 'build', '--base-paths', str(ROOT),
         '--build-base', str(tmp_path / 'build'), '--install-base', str(tmp_path / 'install'),
         '--packages-select', 'scara_smc'], capture_output=True, text=True, timeout=300)
    assert build_run.returncode == 0, build_run.stdout + build_run.stderr
    prefix = tmp_path / 'install' / 'scara_smc'
    lib = prefix / 'lib' / 'scara_smc'
    for exe in ('plant', 'trajectory', 'controller', 'composed'):
        assert (lib / exe).is_file() and os.access(lib / exe, os.X_OK), exe
    assert (prefix / 'share' / 'scara_smc' / 'config' / 'scara_smc.yaml').is_file()
    assert (prefix / 'share' / 'scara_smc' / 'launch' / 'scara_smc.launch.py').is_file()
    # a ROS user's standard test command runs the suite with pytest (here a slice of it)
    common = ['--log-base', str(tmp_path / 'log')]
    paths = ['--base-paths', str(ROOT), '--build-base', str(tmp_path / 'build'),
             '--install-base', str(tmp_path / 'install'), '--packages-select', 'scara_smc']
    test_run = subprocess.run([str(colcon), *common, 'test', *paths, '--pytest-args', '-k',
                               'test_cpu_lists_parse_as_linux_writes_them'],
                              capture_output=True, text=True, timeout=300)
    assert test_run.returncode == 0, test_run.stdout + test_run.stderr
    results = subprocess.run([str(colcon), *common, 'test-result', '--test-result-base',
                              str(tmp_path / 'build' / 'scara_smc')],
                             capture_output=True, text=True, timeout=60)
    assert 'Summary: 5 tests, 0 errors, 0 failures' in results.stdout, results.stdout
    assert (tmp_path / 'install' / 'scara_smc' / 'share' / 'ament_index' / 'resource_index'
            / 'packages' / 'scara_smc').is_file()
    site = next((prefix / 'lib').glob('python3*/site-packages'))
    env = dict(os.environ, PYTHONPATH=str(site), AMENT_PREFIX_PATH=f'{prefix}:{sys.prefix}')
    code = ('from scara_smc import install; print(install.share_path("scara_smc.yaml")); '
            'print(install.executable("experiment"))')
    where = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                           text=True, timeout=60)
    # the installed workspace's files, not the checkout's or the virtual environment's
    assert where.stdout.split() == [
        str(prefix / 'share' / 'scara_smc' / 'config' / 'scara_smc.yaml'),
        str(lib / 'experiment')], where.stdout + where.stderr
    proc = subprocess.Popen([str(lib / 'trajectory')], env=env, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    watcher = Node('install_watcher')
    try:
        deadline = time.monotonic() + 30
        while not any(i.node_name == 'trajectory'
                      for i in watcher.get_publishers_info_by_topic('/setpoint/pose')):
            assert proc.poll() is None, proc.stdout.read()
            assert time.monotonic() < deadline, 'installed trajectory node never appeared'
            rclpy.spin_once(watcher, timeout_sec=0.1)
    finally:
        os.killpg(proc.pid, 2)
        assert proc.wait(timeout=20) == 0
        watcher.destroy_node()


def test_a_typo_in_the_nodes_own_section_stops_it_and_one_under_wildcards_is_warned(tmp_path):
    own = tmp_path / 'own.yaml'
    own.write_text('controller:\n  ros__parameters:\n    control_lwa: sign_smc\n')
    proc = subprocess.run([str(BIN / 'controller'), '--ros-args', '--params-file', str(own)],
                          capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "unknown parameter 'control_lwa'" in proc.stderr and 'control_law' in proc.stderr
    shared = parameter_file(tmp_path / 'shared.yaml', {'contrl_law': 'sign_smc'},
                            contoller={'control_law': 'sign_smc'})
    graph = GraphProcesses(['controller'], shared, tmp_path)
    try:
        wait_until(lambda: 'contrl_law' in graph.log('controller')
                   and 'contoller' in graph.log('controller'), 30.0,
                   lambda: graph.log('controller'), alive=graph.check_alive)
        assert 'closest: control_law' in graph.log('controller')
    finally:
        assert graph.stop()['controller'] == 0
