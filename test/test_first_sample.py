"""The plant's first sample waits for its recorder's own side of the match (real rclpy
nodes in this process): a writer that counts a reader is not yet a reader that counts the
writer, and a volatile sample written in between never reaches the recorder."""
import threading
import time

import pytest
import rclpy
from graph_support import configured
from rclpy.lifecycle import LifecycleNode
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import UInt64
from std_srvs.srv import Trigger

from scara_smc.experiment.graph_calls import GraphTimeout, ObserverRunner, wait_until
from scara_smc.experiment.observer import ExperimentObserver, start_experiment
from scara_smc.names import CLOCK, JOINT_STATES, RECORDER_PROGRESS, TRUE_JOINT_STATES
from scara_smc.nodes.plant_node import PlantNode
from scara_smc.nodes.qos import PROGRESS_QOS, recorder_qos
from scara_smc.nodes.streams import experiment_streams

RECORDER = 'first_sample_recorder'


class ReadersOnly(Node):
    """A recorder's readers of the plant's topics; with ``progress``, its progress topic
    too, on which it says nothing until told."""

    def __init__(self, progress: bool) -> None:
        super().__init__(RECORDER)
        qos = recorder_qos()
        self.readers = [self.create_subscription(JointState, JOINT_STATES, lambda m: None, qos),
                        self.create_subscription(JointState, TRUE_JOINT_STATES,
                                                 lambda m: None, qos),
                        self.create_subscription(Clock, CLOCK, lambda m: None, qos)]
        self.progress = (self.create_publisher(UInt64, f'~/{RECORDER_PROGRESS}', PROGRESS_QOS)
                         if progress else None)


@pytest.fixture
def plant():
    rclpy.init()
    node = configured(PlantNode(parameter_overrides=[
        Parameter("required_subscriber", value=f"/{RECORDER}"),
        Parameter("autostart", value=False)]))
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def writers_matched(plant) -> bool:
    """Every writer the first sample waits for counts the recorder (no look at holdup)."""
    return all(plant._gate._matched(p) for p in plant._gate._publishers)


def spin_with(plant, recorder):
    runner = ObserverRunner([plant, recorder])
    wait_until(lambda: writers_matched(plant), 30.0, lambda: 'the plant never matched')
    return runner


def test_a_recorder_that_reports_progress_holds_the_first_sample_until_it_says_ready(plant):
    recorder = ReadersOnly(progress=True)
    runner = spin_with(plant, recorder)
    try:
        wait_until(lambda: plant._recorder.progress.get_publisher_count() > 0, 30.0,
                   lambda: 'the progress topic never matched')
        # matched on the writers' side and long past start_settle_time: still held
        assert not plant._gate.is_open()  # (the first look starts the settle)
        time.sleep(plant._settle * 3)
        assert not plant._gate.is_open()
        assert any(RECORDER_PROGRESS in held for held in plant._gate.waiting_for()), \
            plant._gate.waiting_for()
        wait_until(lambda: (recorder.progress.publish(UInt64(data=0)), plant._gate.is_open())[1],
                   30.0, lambda: 'the gate never opened after the ready mark')
    finally:
        runner.stop()
        recorder.destroy_node()


def test_a_recorder_that_reports_nothing_is_given_the_settle_time(plant):
    recorder = ReadersOnly(progress=False)
    runner = spin_with(plant, recorder)
    try:
        assert not plant._gate.is_open()  # the first look after the match starts the settle
        assert plant._gate.waiting_for() == ['start_settle_time']
        wait_until(plant._gate.is_open, 30.0, lambda: str(plant._gate.waiting_for()))
    finally:
        runner.stop()
        recorder.destroy_node()


def test_the_experiment_recorder_says_ready_once_its_readers_count_the_writers(plant):
    recorder = ExperimentObserver(experiment_streams('joint_state', lock_step=True),
                                  name=RECORDER, use_sim_time=True)
    runner = spin_with(plant, recorder)
    try:
        wait_until(plant._gate.is_open, 30.0, lambda: str(plant._gate.waiting_for()))
        assert plant._recorder.recorded == 0
        assert all(recorder._stream_subs[s].get_publisher_count() > 0
                   for s in (JOINT_STATES, CLOCK))
    finally:
        runner.stop()
        recorder.destroy_node()


class StartService(LifecycleNode):
    """The plant's ~/start, answered at once; records when it was asked (a lifecycle node:
    start_experiment configures a plant that waits unconfigured)."""

    def __init__(self) -> None:
        super().__init__('spin_check_plant')
        self.asked: list[float] = []
        self.create_service(Trigger, '~/start', self._start)

    def _start(self, request, response):
        self.asked.append(time.monotonic())
        response.success = True
        return response


def test_the_start_waits_until_each_named_node_spins_and_names_one_that_does_not():
    """A node whose topics match may not spin yet (its process still in its start-up): in
    real time its first periods after ~/start would go unanswered."""
    rclpy.init()
    plant = StartService()
    controller = LifecycleNode('spin_check_controller')  # built; nothing spins it yet
    observer = ExperimentObserver([], plant_name='/spin_check_plant', name='spin_check')
    runner = ObserverRunner([plant, observer])
    late = None
    try:
        with pytest.raises(GraphTimeout, match='/spin_check_controller: no answer'):
            start_experiment(observer, 2.0, 0.0, spinning=['/spin_check_controller'])
        assert not plant.asked
        errors: list[BaseException] = []

        def start() -> None:
            try:
                start_experiment(observer, 30.0, 0.0, spinning=['/spin_check_controller'])
            except BaseException as error:  # noqa: BLE001 (re-raised below)
                errors.append(error)
        starting = threading.Thread(target=start)
        starting.start()
        time.sleep(0.5)
        assert not plant.asked  # the controller still does not spin
        spun_from = time.monotonic()
        late = ObserverRunner([controller])
        starting.join(30.0)
        assert not errors and not starting.is_alive(), errors
        assert len(plant.asked) == 1 and plant.asked[0] >= spun_from
    finally:
        runner.stop()
        if late is not None:
            late.stop()
        for node in (plant, controller, observer):
            node.destroy_node()
        rclpy.try_shutdown()


class StartsWithoutAnswering(LifecycleNode):
    """A plant whose ~/start activates it but whose answer comes only once ``answer`` is set
    (as rmw drops a response whose reader it has not matched yet, on a loaded host for
    longer than the caller waits)."""

    def __init__(self) -> None:
        super().__init__('lost_answer_plant')
        self.answer = threading.Event()
        self.create_service(Trigger, '~/start', self._start)

    def _start(self, request, response):
        threading.Thread(target=self.trigger_activate, daemon=True).start()
        self.answer.wait(60.0)
        response.success = True
        return response


def test_a_plant_that_starts_without_its_answer_arriving_starts_the_run():
    """start_experiment takes the plant's own transition to active for its answer: the run
    starts, where waiting for the lost answer would fail it ('plant did not answer')."""
    rclpy.init()
    plant = StartsWithoutAnswering()
    observer = ExperimentObserver([], plant_name='/lost_answer_plant', name='lost_answer',
                                  lifecycle_nodes=['/lost_answer_plant'])
    # the plant's callback blocks its executor: the observer is spun by a thread of its own
    runners = [ObserverRunner([plant]), ObserverRunner([observer])]
    try:
        wait_until(lambda: not observer.transitions.unmatched(), 30.0,
                   lambda: 'the transition events never matched')
        start_experiment(observer, 10.0, 0.0)  # the answer held for longer than this
        assert not plant.answer.is_set()
        assert observer.transitions.reached('/lost_answer_plant', 'active')
    finally:
        plant.answer.set()
        for runner in runners:
            runner.stop()
        for node in (plant, observer):
            node.destroy_node()
        rclpy.try_shutdown()


def test_the_observer_keeps_the_newest_status_of_each_name_not_every_array():
    """/diagnostics comes every second from each node for as long as a run lasts: what the
    observer holds of it must not grow with the run."""
    import tracemalloc

    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    rclpy.init()
    observer = ExperimentObserver([], name='status_keeper')

    def arrive(k: int) -> None:
        observer._on_diagnostics(DiagnosticArray(status=[
            DiagnosticStatus(name='plant: loop', message=f'sample {k}',
                             values=[KeyValue(key='published', value=str(k))] * 20),
            DiagnosticStatus(name='controller: loop',
                             values=[KeyValue(key='samples', value=str(2 * k))])]))
    try:
        for k in range(1000):
            arrive(k)
        tracemalloc.start()
        before, _ = tracemalloc.get_traced_memory()
        for k in range(1000, 4000):
            arrive(k)
        grown, _ = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        assert grown - before < 100_000  # bytes, for 3000 arrays of about 2 kB
        plant = observer.latest_status('plant: loop')
        assert plant['published'] == '3999' and plant['_message'] == 'sample 3999'
        assert observer.latest_status('controller: loop')['samples'] == '7998'
        assert observer.latest_status('trajectory: setpoints') is None
    finally:
        observer.destroy_node()
