"""The nodes as managed (lifecycle) nodes, driven through the lifecycle_msgs services as
`ros2 lifecycle set` and a lifecycle manager call them: their states, a refused transition,
and a second run in the same processes through deactivate, cleanup, configure, activate."""
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from graph_support import (
    SEPARATE,
    GraphProcesses,
    answered,
    parameter_file,
    real_time_observer_runner,
)
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.node import Node
from sensor_msgs.msg import JointState

from scara_smc.experiment.graph_calls import ObserverRunner, set_node_parameters, wait_until
from scara_smc.names import COMMAND_TOPICS, DIAGNOSTICS, JOINT_STATES
from scara_smc.nodes.qos import DIAGNOSTICS_QOS, stream_qos
from scara_smc.params import build, parameters
from scara_smc.params.node_parameters import typed

SHORT_PATH = {'ramp_up_duration': 0.1, 'cruise_duration': 0.1, 'ramp_down_duration': 0.1,
              'hold_duration': 0.05}
SAMPLES = build.sample_count(0.001, build.path(typed('trajectory', parameters.node_values(
    'trajectory', overrides={f'path.{k}': v for k, v in SHORT_PATH.items()})).path).duration) + 1

pytestmark = pytest.mark.usefixtures('ros_context')

# s from a node's shutdown answered to its process's exit: the bound (the process
# exits once the transition is answered, after its flush of what subscribers still miss)
SHUTDOWN_EXIT_BOUND_S = 5.0

# the state each transition asked for here ends in
TARGET_STATES = {Transition.TRANSITION_CONFIGURE: 'inactive',
                 Transition.TRANSITION_ACTIVATE: 'active',
                 Transition.TRANSITION_DEACTIVATE: 'inactive',
                 Transition.TRANSITION_CLEANUP: 'unconfigured'}


class Manager(Node):
    """Calls the nodes' lifecycle services and counts the loop's messages."""

    def __init__(self, time_mode: str = 'lock_step') -> None:
        super().__init__('lifecycle_test_manager')
        self.states = self.commands = 0
        self.stamps: list[int] = []
        self.efforts: list[tuple] = []
        self.status: dict[str, dict[str, str]] = {}  # the newest key-values of each status
        self._clients_by_name: dict = {}
        self.calls_repeated = False  # the last answered call was made more than once
        qos = stream_qos(time_mode)
        self.create_subscription(JointState, JOINT_STATES, self._on_state, qos)
        self.create_subscription(JointState, COMMAND_TOPICS['joint_state'], self._on_command,
                                 qos)
        self.create_subscription(DiagnosticArray, DIAGNOSTICS, self._on_diagnostics,
                                 DIAGNOSTICS_QOS)

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            self.status[status.name] = {kv.key: kv.value for kv in status.values}

    def _on_state(self, msg) -> None:
        self.states += 1
        self.stamps.append(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)
        self.efforts.append(tuple(msg.effort))

    def _on_command(self, msg) -> None:
        self.commands += 1

    def _call(self, service_type, name: str, request):
        """One answered call. A client is kept per service, and a call whose response is
        lost is made again: Fast DDS may send a response before it has matched the new
        client's response reader ('failed to send response'), and the transitions asked
        for here are refused, not repeated, when they were taken."""
        if name not in self._clients_by_name:
            self._clients_by_name[name] = self.create_client(service_type, name)
        client = self._clients_by_name[name]
        wait_until(client.service_is_ready, 30.0, lambda: f'no {name}')
        pending = []

        def ask(attempt):
            pending[:] = [client.call_async(request)]
            wait_until(pending[0].done, 4.0, lambda: f'{name} unanswered')
            self.calls_repeated = attempt > 0
            return pending[0].result()
        return answered(ask, 5, name, lambda: client.remove_pending_request(pending[0]))

    def state(self, node: str) -> str:
        return self._call(GetState, f'/{node}/get_state', GetState.Request()).current_state.label

    def shutdown(self, node: str) -> bool:
        """``ros2 lifecycle set NODE shutdown``: the label names the shutdown of any state."""
        request = ChangeState.Request(transition=Transition(label='shutdown'))
        if self._call(ChangeState, f'/{node}/change_state', request).success:
            return True
        return self.calls_repeated and self.state(node) == 'finalized'

    def change(self, node: str, transition: int) -> bool:
        """Whether the node took ``transition``: a repeated call whose first one was
        taken (its answer lost) is refused, and the node's state then says."""
        request = ChangeState.Request(transition=Transition(id=transition))
        if self._call(ChangeState, f'/{node}/change_state', request).success:
            return True
        return self.calls_repeated and self.state(node) == TARGET_STATES[transition]


def test_the_nodes_are_managed_nodes_and_run_twice_in_the_same_processes(tmp_path):
    params = parameter_file(tmp_path / 'p.yaml', {'path': SHORT_PATH, 'required_subscriber': ''},
                            plant={'autostart': False})
    manager = Manager()
    runner = ObserverRunner([manager])
    graph = GraphProcesses(SEPARATE, params, tmp_path)
    try:
        wait_until(lambda: manager.count_publishers(COMMAND_TOPICS['joint_state']) >= 1, 30.0,
                   lambda: 'no controller', alive=graph.check_alive)
        # the trajectory and the controller configured and activated themselves (autostart);
        # the plant waits unconfigured for its manager (autostart false)
        assert {n: manager.state(n) for n in SEPARATE} == {
            'plant': 'unconfigured', 'trajectory': 'active', 'controller': 'active'}
        assert manager.change('plant', Transition.TRANSITION_CONFIGURE), graph.log('plant')
        assert manager.state('plant') == 'inactive'
        assert manager.states == 0

        def run_once(runs: int) -> None:
            wait_until(lambda: manager.change('plant', Transition.TRANSITION_ACTIVATE), 20.0,
                       lambda: graph.log('plant')[-2000:], alive=graph.check_alive)
            wait_until(lambda: graph.log('plant').count('experiment complete') == runs, 60.0,
                       lambda: f'{manager.states} states, {manager.commands} commands\n'
                       + graph.log('plant')[-2000:], alive=graph.check_alive)
            assert manager.state('plant') == 'active'
            assert not manager.change('plant', Transition.TRANSITION_ACTIVATE)  # not valid

        run_once(1)
        wait_until(lambda: manager.commands >= SAMPLES, 10.0, lambda: str(manager.commands))
        assert manager.states == SAMPLES
        # a parameter that the run fixes is refused while the node is configured
        hold = {'path.hold_duration': SHORT_PATH['hold_duration'] + 0.05}
        refused = set_node_parameters(manager, '/plant', hold, 20.0)
        assert refused and 'fixed by the run from configure to cleanup' in refused[0], refused
        # another run: every node back to unconfigured, then configured and activated anew
        for node in SEPARATE:
            assert manager.change(node, Transition.TRANSITION_DEACTIVATE), node
            assert manager.change(node, Transition.TRANSITION_CLEANUP), node
            assert manager.state(node) == 'unconfigured'
        # what is set while unconfigured is what the next configure builds the run with: a
        # gain of the law, and the path (50 samples more)
        gain = 'chattering_free_smc.update_gain'
        assert not set_node_parameters(manager, '/controller', {gain: [0.06, 0.07]}, 20.0)
        for node in SEPARATE:
            assert not set_node_parameters(manager, f'/{node}', hold, 20.0), node
        assert set_node_parameters(manager, '/plant', {'path.hold_duration': -1.0}, 20.0)
        for node in SEPARATE:
            assert manager.change(node, Transition.TRANSITION_CONFIGURE), graph.log(node)
        for node in ('controller', 'trajectory'):
            assert manager.state(node) == 'inactive'
            assert manager.change(node, Transition.TRANSITION_ACTIVATE), node
        run_once(2)
        longer = SAMPLES + 50
        wait_until(lambda: manager.commands >= SAMPLES + longer, 10.0,
                   lambda: str(manager.commands))
        assert manager.states == SAMPLES + longer
        assert manager.stamps[SAMPLES] == manager.stamps[0]  # the second run from sample 0
        assert 'intruder' not in ''.join(graph.log(n) for n in SEPARATE)
        wait_until(lambda: manager.status.get('controller: loop', {}).get(gain) == '[0.06, 0.07]',
                   10.0, lambda: str(manager.status.get('controller: loop')))
        # shutdown from each state is answered success, and the process exits 0 at once
        assert manager.change('trajectory', Transition.TRANSITION_DEACTIVATE)
        assert manager.change('controller', Transition.TRANSITION_DEACTIVATE)
        assert manager.change('controller', Transition.TRANSITION_CLEANUP)
        for node in SEPARATE:  # active, inactive, unconfigured
            assert manager.shutdown(node), graph.log(node)[-2000:]
            asked = time.monotonic()
            code = graph.procs[node].wait(timeout=30)
            assert code == 0, graph.log(node)[-2000:]
            assert time.monotonic() - asked < SHUTDOWN_EXIT_BOUND_S, graph.log(node)[-2000:]
        assert 'shutdown (from active), requested by ~/change_state from ' \
            '/lifecycle_test_manager' in graph.log('plant')
    finally:
        graph.stop()
        runner.stop()
        manager.destroy_node()


def test_deactivating_the_plant_in_real_time_is_safe_torque_off_for_the_rest_of_the_run(
        tmp_path):
    # a hold far longer than the test needs: on a slow host, the deactivation must come
    # while the run still goes on (the test ends the processes once it has judged)
    params = parameter_file(tmp_path / 'p.yaml', {
        'path': {**SHORT_PATH, 'hold_duration': 60.0}, 'required_subscriber': '',
        'time_mode': 'real_time', 'scheduling': {'policy': 'other'}},
        plant={'autostart': False})
    manager = Manager(time_mode='real_time')
    runner = real_time_observer_runner(manager)  # not starved by the loop on a slow host
    graph = GraphProcesses(SEPARATE, params, tmp_path)
    try:
        wait_until(lambda: manager.count_publishers(COMMAND_TOPICS['joint_state']) >= 1, 30.0,
                   lambda: 'no controller', alive=graph.check_alive)
        assert manager.change('plant', Transition.TRANSITION_CONFIGURE), graph.log('plant')
        wait_until(lambda: manager.change('plant', Transition.TRANSITION_ACTIVATE), 20.0,
                   lambda: graph.log('plant')[-2000:], alive=graph.check_alive)
        wait_until(lambda: manager.commands >= 50, 30.0, lambda: str(manager.commands),
                   alive=graph.check_alive)
        assert manager.change('plant', Transition.TRANSITION_DEACTIVATE)
        # (real time: a state's stamp is the wall clock; one stamped a period after the
        # answer carries the torque of a period that began after the deactivation)
        deactivated_ns = time.time_ns() + 2_000_000

        def after() -> list:
            return [effort for stamp, effort in zip(manager.stamps, manager.efforts)
                    if stamp > deactivated_ns]
        # the joint states go on, with no torque applied (a slow host misses periods and
        # a loaded observer misses states: how many come, and when, is the host's)
        wait_until(lambda: len(after()) >= 10, 30.0,
                   lambda: f'{len(after())} states after deactivate; '
                   + graph.log('plant')[-1500:], alive=graph.check_alive)
        assert all(effort == (0.0, 0.0) for effort in after()), after()[:5]
        before = [effort for stamp, effort in zip(manager.stamps, manager.efforts)
                  if stamp < deactivated_ns - 4_000_000]
        assert any(effort != (0.0, 0.0) for effort in before)  # the commands drove the arm
        assert manager.state('plant') == 'inactive'
        log = graph.log('plant')
        assert 'deactivated during the run: safe torque off' in log
        assert 'experiment complete' not in log, log[-1500:]  # still within the run
    finally:
        graph.stop()
        runner.stop()
        manager.destroy_node()
