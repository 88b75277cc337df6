"""What a ROS 2 user does by hand: the standalone recorder with autostarting nodes, the
plant's choice after the run, the controller's state after it, start-up readiness."""
import signal
import subprocess
import time

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, TwistStamped
from graph_support import BIN, SEPARATE, GraphProcesses, parameter_file
from rclpy.node import Node
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from scara_smc.experiment.graph_calls import (
    ObserverRunner,
    call_service,
    set_node_parameters,
    wait_until,
)
from scara_smc.experiment.lifecycle_watch import bring_up
from scara_smc.names import (
    ALREADY_STARTED,
    CLOCK,
    COMMAND_TOPICS,
    DIAGNOSTICS,
    JOINT_STATES,
    SETPOINT_POSE,
    SETPOINT_TWIST,
)
from scara_smc.nodes.qos import DIAGNOSTICS_QOS, LATCHED_QOS, MARKER_QOS, stream_qos
from scara_smc.params import build, parameters
from scara_smc.params.node_parameters import typed
from scara_smc.records.bag_analysis import read_record
from scara_smc.records.bag_reading import read_messages

SHORT_PATH = {'ramp_up_duration': 0.2, 'cruise_duration': 0.2, 'ramp_down_duration': 0.2,
              'hold_duration': 0.1}
SAMPLES = build.sample_count(0.001, build.path(typed('trajectory', parameters.node_values(
    'trajectory', overrides={f'path.{k}': v for k, v in SHORT_PATH.items()})).path).duration) + 1


pytestmark = pytest.mark.usefixtures('ros_context')  # rclpy for the whole module


class Watcher(Node):
    """Counts joint states and commands and keeps the newest status of each name."""

    def __init__(self) -> None:
        super().__init__('ros_user_watcher')
        self.states = self.commands = 0
        self.status = {}
        self.hardware_ids = {}
        qos = stream_qos('lock_step')
        self.create_subscription(JointState, JOINT_STATES, self._on_state, qos)
        self.create_subscription(JointState, COMMAND_TOPICS['joint_state'],
                                 self._on_command, qos)
        self.create_subscription(DiagnosticArray, DIAGNOSTICS, self._on_diagnostics,
                                 DIAGNOSTICS_QOS)

    def _on_state(self, msg) -> None:
        self.states += 1

    def _on_command(self, msg) -> None:
        self.commands += 1

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            self.status[status.name] = (status.level, status.message,
                                        {kv.key: kv.value for kv in status.values})
            self.hardware_ids[status.name] = status.hardware_id


def test_standalone_recorder_with_autostarting_nodes_records_from_sample_0(tmp_path):
    bag = tmp_path / 'bag'
    recorder = subprocess.Popen([str(BIN / 'recorder'), '-o', str(bag)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    graph = None
    try:
        params = parameter_file(tmp_path / 'p.yaml', {
            'path': SHORT_PATH, 'required_subscriber': '/scara_smc_recorder'})
        graph = GraphProcesses(SEPARATE, params, tmp_path)  # autostart: true
        wait_until(lambda: 'experiment complete' in graph.log('plant'), 60.0,
                   lambda: graph.log('plant'), alive=graph.check_alive)
        time.sleep(0.5)
        recorder.send_signal(signal.SIGINT)
        out, err = recorder.communicate(timeout=30)
    finally:
        if recorder.poll() is None:
            recorder.kill()
        if graph is not None:
            graph.stop()
    assert recorder.returncode == 0, err
    assert 'Traceback' not in err and 'warning' not in err, err
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    for topic in ('/joint_states', '/setpoint/pose', '/joint_commands', '/clock'):
        assert counts[topic] == SAMPLES, counts
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['ros_distro'] in ('jazzy', __import__('os').environ.get('ROS_DISTRO'))
    # the nodes' parameters, read from their services, as experiment stores the run's
    stored = read_messages(bag)[1]
    assert stored['trajectory']['path.cruise_duration'] == SHORT_PATH['cruise_duration']
    assert stored['plant']['required_subscriber'] == '/scara_smc_recorder'
    assert stored['controller']['chattering_free_smc.update_gain'] == (
        parameters.graph_values()['controller']['chattering_free_smc.update_gain'])


def test_standalone_recorder_says_what_each_topic_misses(tmp_path):
    """Started after the nodes have run (nothing waits for it), the recorder names, per
    topic, what the nodes published and the bag does not hold, and how to avoid it."""
    params = parameter_file(tmp_path / 'p.yaml', {'path': SHORT_PATH, 'required_subscriber': '',
                                                  'diagnostics_period': 0.2})
    graph = GraphProcesses(SEPARATE, params, tmp_path)  # autostart: true
    recorder = None
    try:
        wait_until(lambda: 'experiment complete' in graph.log('plant'), 60.0,
                   lambda: graph.log('plant'), alive=graph.check_alive)
        bag = tmp_path / 'bag'
        recorder = subprocess.Popen([str(BIN / 'recorder'), '-o', str(bag)],
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        out = recorder.stdout.readline()  # connected: 'recording ...'
        watcher = Watcher()  # the recorder has every node's status once a watcher has them
        runner = ObserverRunner([watcher])
        try:
            wait_until(lambda: {'plant: loop', 'trajectory: setpoints', 'controller: loop'}
                       <= watcher.status.keys(), 30.0, lambda: str(sorted(watcher.status)))
        finally:
            runner.stop()
            watcher.destroy_node()
        time.sleep(1.0)  # a few more of each, 0.2 s apart
        recorder.send_signal(signal.SIGINT)
        rest, err = recorder.communicate(timeout=30)
        out += rest
    finally:
        if recorder is not None and recorder.poll() is None:
            recorder.kill()
        graph.stop()
    assert recorder.returncode == 0, err
    assert 'recording' in out, out + err
    for topic in ('joint_states', 'setpoint/pose', 'joint_commands', 'controller/force'):
        assert f'{topic}: {SAMPLES} of {SAMPLES} messages the nodes published are not in the ' \
               'bag' in err, err
    assert 'required_subscriber:=/scara_smc_recorder' in err, err
    assert read_messages(bag)[1]['plant']['autostart'] is True


def test_recorder_help_names_only_options_it_has():
    out = subprocess.run([str(BIN / 'recorder'), '--help'], capture_output=True, text=True,
                         timeout=30).stdout
    assert '--real-time' not in out and '--time-mode' in out
    assert 'required_subscriber:=/scara_smc_recorder' in out.replace('\n', ' ').replace(
        '  ', ' ')


@pytest.mark.parametrize('output, reason', [
    ('{tmp}/exists', 'exists already'), ('{tmp}/afile/bag', 'is not a folder'),
    ('', 'an empty path'), ('/proc/no_such_folder/bag', 'cannot create'),
])
def test_recorder_refuses_an_output_it_cannot_create_in_one_line(tmp_path, output, reason):
    (tmp_path / 'exists').mkdir()
    (tmp_path / 'afile').write_text('')
    proc = subprocess.run([str(BIN / 'recorder'), '-o', output.format(tmp=tmp_path)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert reason in proc.stderr and 'Traceback' not in proc.stderr, proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith('recorder: '), proc.stderr


@pytest.mark.parametrize('ros_args, reason', [
    (['-p', 'scheduling.polcy:=fifo'], "unknown parameter 'scheduling.polcy'"),
    (['-p', 'scheduling.policy:=banana'], "'scheduling.policy'"),
    (['--params-file', '/no/such/file.yaml'], 'file.yaml'),
])
def test_recorder_refuses_a_bad_parameter_in_one_line_before_it_starts(tmp_path, ros_args,
                                                                        reason):
    proc = subprocess.run([str(BIN / 'recorder'), '-o', str(tmp_path / 'bag'), '--ros-args',
                           *ros_args], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('recorder: ') and reason in lines[0], \
        proc.stderr
    assert not (tmp_path / 'bag').exists()


@pytest.mark.parametrize('after_run', ['hold', 'exit'])
def test_the_plant_after_the_run_and_the_controller_reports_complete(tmp_path, after_run):
    params = parameter_file(tmp_path / 'p.yaml', {'path': SHORT_PATH, 'required_subscriber': ''},
                            plant={'after_run': after_run, 'hold_publish_period': 0.05,
                                   'autostart': False})
    watcher = Watcher()
    runner = ObserverRunner([watcher])
    graph = GraphProcesses(SEPARATE, params, tmp_path,
                           extra_args={'controller': ['-p', 'use_sim_time:=false']})
    try:
        start_when_connected(watcher, graph)
        wait_until(lambda: watcher.commands >= SAMPLES, 60.0,
                   lambda: f'{watcher.commands} commands',
                   alive=graph.check_alive if after_run == 'hold' else None)
        if after_run == 'exit':
            assert graph.procs['plant'].wait(timeout=30) == 0
        else:
            wait_until(lambda: watcher.states >= SAMPLES + 5, 10.0,
                       lambda: f'{watcher.states} states: the plant does not hold')
        wait_until(lambda: watcher.status.get('controller: loop', (0, ''))[1].endswith(
            'complete'), 10.0, lambda: str(watcher.status.get('controller: loop')))
        level, message, values = watcher.status['controller: loop']
        assert level == DiagnosticStatus.OK and values['finished'] == 'True'
        time.sleep(0.3)
        assert watcher.commands == SAMPLES  # no command in answer to a held state
        if after_run == 'hold':
            wait_until(lambda: int(watcher.status['controller: loop'][2]['states_after_run'])
                       > 0, 10.0, lambda: str(watcher.status['controller: loop']))
            assert watcher.status['controller: loop'][0] == DiagnosticStatus.OK  # not stale
            viewer_comes_late_and_sees_the_arm_and_the_path()
            again, _ = call_start(watcher)
            assert not again.success and 'complete' in again.message, again.message
            refused = set_node_parameters(watcher, '/plant', {'autostart': True}, 10.0)
            assert len(refused) == 1 and "until the node's first sample" in refused[0], refused
            plant = watcher.status['plant: loop'][2]
            assert 'answered_in_time' not in plant and 'missed_periods' not in plant, plant
        assert 'use_sim_time:=false is not applied' in graph.log('controller')
    finally:
        graph.stop()
        runner.stop()
        watcher.destroy_node()


def viewer_comes_late_and_sees_the_arm_and_the_path() -> None:
    """A viewer (RViz) started after the run: the path and the arm at rest arrive at once
    (transient local), and the held arm keeps coming."""
    viewer = Node('late_viewer')
    got = {'arm': [], 'path': []}
    viewer.create_subscription(MarkerArray, '/plant/markers', got['arm'].append, MARKER_QOS)
    viewer.create_subscription(MarkerArray, '/trajectory/path_markers', got['path'].append,
                               LATCHED_QOS)
    runner = ObserverRunner([viewer])
    try:
        wait_until(lambda: got['path'] and len(got['arm']) > 1, 10.0,
                   lambda: f"late viewer: {len(got['path'])} path, {len(got['arm'])} arm")
        assert got['path'][0].markers[0].ns == 'path'
        assert len(got['path'][0].markers[0].points) > 2
    finally:
        runner.stop()
        viewer.destroy_node()


def call_start(node: Node) -> tuple[Trigger.Response, bool]:
    """One call of /plant/start, and whether it was sent again (while unanswered: a response
    can be lost in discovery, so an earlier request may have started the plant)."""
    client = node.create_client(Trigger, '/plant/start')
    wait_until(client.service_is_ready, 30.0, lambda: 'no /plant/start')
    answer = call_service(client, Trigger.Request(), 10.0, lambda: '/plant/start unanswered')
    node.destroy_client(client)
    return answer


def start_when_connected(watcher: Watcher, graph: GraphProcesses) -> None:
    """Configure the plant (autostart false: it waits unconfigured) as a lifecycle manager
    does, and start it once the watcher is matched with the plant and the controller."""
    bring_up(watcher, '/plant', 'inactive', 30.0, alive=graph.check_alive)
    wait_until(lambda: watcher.count_publishers(JOINT_STATES) >= 1
               and watcher.count_publishers(COMMAND_TOPICS['joint_state']) >= 1,
               30.0, lambda: 'watcher not connected', alive=graph.check_alive)
    time.sleep(0.5)  # discovery is one-sided for a moment
    deadline = time.monotonic() + 20.0
    while not (answer := call_start(watcher))[0].success:
        response, resent = answer
        if resent and response.message == ALREADY_STARTED:
            return
        assert time.monotonic() < deadline, response.message
        time.sleep(0.2)


class FakeGraph(Node):
    """A 'controller' that publishes commands and subscribes to joint states only, a
    'trajectory' publishing setpoints, and a 'recorder' subscribed to the setpoints."""

    def __init__(self, name: str, publish=(), subscribe=()) -> None:
        super().__init__(name)
        qos = stream_qos('lock_step')
        types = {JOINT_STATES: JointState, COMMAND_TOPICS['joint_state']:
                 JointState, SETPOINT_POSE: PoseStamped,
                 SETPOINT_TWIST: TwistStamped, CLOCK: Clock}
        self.pubs = [self.create_publisher(types[t], t, qos) for t in publish]
        self.subs = [self.create_subscription(types[t], t, lambda m: None, qos)
                     for t in subscribe]


def test_a_recorder_on_the_setpoints_does_not_stand_in_for_the_controller(tmp_path):
    params = parameter_file(tmp_path / 'p.yaml', {'required_subscriber': ''},
                            plant={'autostart': False})
    graph = GraphProcesses(['plant'], params, tmp_path)
    setpoints = (SETPOINT_POSE, SETPOINT_TWIST)
    controller = FakeGraph('controller', publish=[COMMAND_TOPICS['joint_state']],
                           subscribe=[JOINT_STATES])
    others = [FakeGraph('trajectory', publish=setpoints),
              FakeGraph('scara_smc_recorder', subscribe=setpoints)]
    runner = ObserverRunner([controller, *others])
    client = controller.create_client(Trigger, '/plant/start')
    try:
        wait_until(client.service_is_ready, 30.0, lambda: 'no ~/start',
                   alive=graph.check_alive)

        def answer():  # (sent again while unanswered: a response can be lost in discovery)
            return call_service(client, Trigger.Request(), 10.0, lambda: '~/start unanswered')[0]
        deadline = time.monotonic() + 20.0
        while 'publisher on' in (response := answer()).message and time.monotonic() < deadline:
            time.sleep(0.2)  # until discovery has shown the fake nodes to the plant
        assert not response.success
        assert '/controller subscribed to /setpoint/pose' in response.message, response.message
        assert '/controller subscribed to /setpoint/twist' in response.message
        assert '/joint_states' not in response.message
        # a lock-step trajectory that has not subscribed to the plant's clock would miss the
        # first one and never publish
        assert '/trajectory subscribed to /clock' in response.message, response.message
        controller.subs += [controller.create_subscription(
            t, topic, lambda m: None, stream_qos('lock_step'))
            for t, topic in ((PoseStamped, setpoints[0]), (TwistStamped, setpoints[1]))]
        trajectory = others[0]
        trajectory.subs.append(trajectory.create_subscription(
            Clock, CLOCK, lambda m: None, stream_qos('lock_step')))
        deadline = time.monotonic() + 20.0
        while not (response := answer()).success and time.monotonic() < deadline:
            time.sleep(0.2)
        assert response.success, response.message
    finally:
        graph.stop()
        runner.stop()
        for node in (controller, *others):
            node.destroy_node()


def test_two_arms_in_namespaces_of_their_own_share_a_domain_in_lock_step(tmp_path):
    """Every node of each arm started with -r __ns:=/armN: each plant's lock-step clock and
    each node's time source are in the arm's namespace (/armN/clock), so neither trajectory
    takes the other plant for an intruder and both runs complete; on /diagnostics each
    node's statuses carry its fully qualified name."""
    params = parameter_file(tmp_path / 'p.yaml', {'autostart': True, 'required_subscriber': '',
                                                  'path': SHORT_PATH,
                                                  'diagnostics_period': 0.2})
    graphs = {}
    watcher = Watcher()
    runner = ObserverRunner([watcher])
    try:
        for arm in ('arm1', 'arm2'):
            (tmp_path / arm).mkdir()
            graphs[arm] = GraphProcesses(SEPARATE, params, tmp_path / arm,
                                         extra_args=dict.fromkeys(SEPARATE,
                                                                  ['-r', f'__ns:=/{arm}']))
        for graph in graphs.values():
            wait_until(lambda g=graph: f'experiment complete: {SAMPLES} samples' in g.log('plant'),
                       90.0, lambda g=graph: g.log('plant') + g.log('trajectory'),
                       alive=graph.check_alive)
        for graph in graphs.values():
            assert 'intruder' not in graph.log('trajectory') + graph.log('plant')
            # the controller logs its last sample just after sending its command, which the
            # plant's line may precede
            wait_until(lambda g=graph: 'samples answered' in g.log('controller'), 10.0,
                       lambda g=graph: g.log('controller'))
        wanted = {f'{arm}/{node}: {task}': f'/{arm}/{node}' for arm in graphs
                  for node, task in (('plant', 'loop'), ('controller', 'loop'),
                                     ('trajectory', 'setpoints'), ('plant', 'scheduling'))}
        wait_until(lambda: wanted.keys() <= watcher.hardware_ids.keys(), 10.0,
                   lambda: str(sorted(watcher.hardware_ids)))
        assert {name: watcher.hardware_ids[name] for name in wanted} == wanted
        assert not any(name.startswith(('plant:', 'controller:', 'trajectory:'))
                       for name in watcher.hardware_ids), sorted(watcher.hardware_ids)
    finally:
        runner.stop()
        watcher.destroy_node()
        codes = {arm: graph.stop() for arm, graph in graphs.items()}
    assert codes == {arm: dict.fromkeys(SEPARATE, 0) for arm in graphs}, codes


def test_experiments_in_namespaces_of_their_own_share_a_domain(tmp_path):
    """Two `experiment --namespace` runs at once on one ROS_DOMAIN_ID: each graph, its clock,
    its statuses and its recorder in its namespace, both complete with every sample; a run
    at the root of that domain is refused, naming --namespace."""
    import json
    import os

    from scara_smc.nodes.ros_env import claim_domain_id
    domain = claim_domain_id(shared=True)  # free of other sessions' graphs, open to these
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    path = build.path(typed('trajectory', parameters.node_values('trajectory')).path)
    samples = build.sample_count(0.001, path.duration) + 1  # the paper's path: tracked
    runs = {arm: subprocess.Popen([str(BIN / 'experiment'), '--runs-dir', str(tmp_path), '--name',
                                   arm, '--namespace', arm, '--no-report', '--quiet'],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                  env=env) for arm in ('arm1', 'arm2')}
    try:
        root = subprocess.run([str(BIN / 'experiment'), '--runs-dir', str(tmp_path / 'root'),
                               '--quiet', '--no-report'], capture_output=True, text=True,
                              timeout=60, env=env)
        ended = {arm: proc.communicate(timeout=180) for arm, proc in runs.items()}
    finally:
        for proc in runs.values():
            if proc.poll() is None:
                proc.kill()
    assert root.returncode == 2 and '--namespace' in root.stderr, root.stderr
    for arm, proc in runs.items():
        assert proc.returncode == 0, (proc.returncode, *ended[arm], sorted(
            (tmp_path / arm).glob('*')))
        facts = json.loads((tmp_path / arm / 'run.json').read_text())
        assert facts['namespace'] == f'/{arm}' and facts['clock_topic'] == f'/{arm}/clock'
        assert facts['missing_messages'] == {}
        with AnyReader([tmp_path / arm / 'bag']) as reader:
            counts = {c.topic: c.msgcount for c in reader.connections}
        for topic in ('joint_states', 'setpoint/pose', 'joint_commands', 'clock'):
            assert counts[f'/{arm}/{topic}'] == samples, counts
        assert not any(t.startswith('/arm2' if arm == 'arm1' else '/arm1') for t in counts)
        statuses = {s.name for array in read_messages(tmp_path / arm / 'bag')[0]['/diagnostics']
                    for s in array.status}
        assert f'{arm}/plant: loop' in statuses, statuses
        record = read_record(tmp_path / arm / 'bag')  # the arm's own statuses, not the other's
        assert record.plant_loop['_message'] == 'complete' and record.problems == [], record
