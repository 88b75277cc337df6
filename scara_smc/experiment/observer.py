"""A node that watches an experiment graph: waits until it is connected, starts the plant,
collects every message of the experiment's topics and tells when the run is complete.

Used by the recorder, the orchestrator and the tests. It subscribes with the graph's own
stream QoS and reports on ``~/progress`` how many joint states it has received, which the
lock-step plant waits for when the observer is its required_subscriber: so it receives
every message however far behind it falls.
"""
from __future__ import annotations

import threading
import time
from typing import Any, Callable, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from std_msgs.msg import UInt64
from std_srvs.srv import Trigger

from scara_smc.experiment.graph_calls import (
    GraphTimeout,
    call_service,
    wait_until,
)
from scara_smc.experiment.lifecycle_watch import TransitionWatch, bring_up, node_state
from scara_smc.names import (
    ALREADY_STARTED,
    CONTROLLER_LOOP,
    DIAGNOSTICS,
    JOINT_STATES,
    LOOP_STATUSES,
    PLANT_LOOP,
    RECORDER_PROGRESS,
    RUN_COMPLETE,
    TRAJECTORY_SETPOINTS,
    of_node,
)
from scara_smc.nodes.graph import (
    InputGuard,
    Writers,
    steady_clock,
    unnamed_endpoints,
)
from scara_smc.nodes.qos import (
    DIAGNOSTICS_QOS,
    LATCHED_QOS,
    MARKER_QOS,
    PROGRESS_QOS,
    RECORDER_PROGRESS_EVERY,
    RECORDER_READY_INTERVAL,
    recorder_qos,
)
from scara_smc.nodes.ros_parameters import apply_time_mode
from scara_smc.nodes.streams import Stream


class ExperimentObserver(Node):
    """Subscribes to the experiment's streams and drives its start.

    ``on_message(topic, msg)`` is called for every message (raw CDR bytes when ``raw``);
    without it, messages are kept in ``messages[topic]``.
    """

    def __init__(self, streams: list[Stream], *, raw: bool = False,
                 on_message: Callable[[str, Any], None] | None = None,
                 plant_name: str = '/plant', name: str = 'experiment_observer',
                 use_sim_time: bool = False, namespace: str = '',
                 lifecycle_nodes: Sequence[str] = ()) -> None:
        # namespace: the graph's ('/arm1'), as its nodes are started with -r __ns:=/arm1;
        # the observer's relative topics resolve in it and its statuses are named in it
        super().__init__(name, namespace=namespace or '/')
        self._status_prefix = namespace.strip('/') + '/' if namespace.strip('/') else ''
        if use_sim_time:
            apply_time_mode(self, 'lock_step')
        self._sim_time = use_sim_time
        self._clock_now = self.get_clock().now
        self.streams = streams
        self.messages: dict[str, list] = {s.topic: [] for s in streams}
        self.counts: dict[str, int] = {s.topic: 0 for s in streams}
        self._on_message = on_message
        self._lock = threading.Lock()
        qos = recorder_qos()
        self._stream_subs = {
            s.topic: self.create_subscription(
                s.type, s.topic, self._handler(s.topic),
                qos if s.per_period else LATCHED_QOS if s.latched
                else DIAGNOSTICS_QOS if s.topic == DIAGNOSTICS
                else MARKER_QOS, raw=raw)
            for s in streams}
        self.plant_name = plant_name
        self._start_client = self.create_client(Trigger, f'{plant_name}/start')
        self._progress_pub = self.create_publisher(UInt64, f'~/{RECORDER_PROGRESS}',
                                                   PROGRESS_QOS)
        self._progress = UInt64()
        # until the first per-period message: 'ready' (progress 0) once the plant's streams
        # count their writers, for the plant's first sample (PlantNode._recorder_unready)
        self._plant_streams = [self._stream_subs[s.topic] for s in streams
                               if s.per_period and s.publisher == 'plant']
        self._ready_timer = self.create_timer(RECORDER_READY_INTERVAL, self._say_ready,
                                              clock=steady_clock())
        # the newest status of each name: a run of hours gets thousands of arrays
        self._statuses: dict[str, DiagnosticStatus] = {}
        diagnostics = self.create_subscription(DiagnosticArray, DIAGNOSTICS,
                                               self._on_diagnostics, DIAGNOSTICS_QOS)
        # the latched ~/run_complete received, not yet judged (see run_complete)
        self._run_complete_received: int | None = None
        complete = self.create_subscription(UInt64, of_node(plant_name, RUN_COMPLETE),
                                            self._on_run_complete, LATCHED_QOS)
        self._run_complete_topic = complete.topic_name
        # every per-period stream has one publisher, the node of the graph that owns it; the
        # end of the run comes from the plant only, statuses from the graph's nodes only
        own = namespace.rstrip('/')
        graph_nodes = {f'{own}/{s.publisher}' for s in streams if s.publisher} | {plant_name}
        # /diagnostics is every graph's: in a namespace, the nodes of other namespaces (other
        # arms) write there too, their statuses named after them
        diagnostics_writers = Writers(frozenset(graph_nodes), outside=own)
        self.guard = InputGuard(self, {
            **{self._stream_subs[s.topic].topic_name: {f'{own}/{s.publisher}'}
               for s in streams if s.per_period and s.publisher},
            complete.topic_name: {plant_name}, diagnostics.topic_name: diagnostics_writers})
        self._guard_lock = threading.Lock()
        # lifecycle_nodes (fully qualified names): every transition they announce
        self.transitions = TransitionWatch(self, lifecycle_nodes)

    def check_guard(self) -> dict[str, set[str]]:
        """InputGuard.check() (from any thread)."""
        with self._guard_lock:
            return self.guard.check()

    def _on_run_complete(self, msg: UInt64) -> None:
        self._run_complete_received = msg.data

    @property
    def run_complete(self) -> int | None:
        """The samples the plant published, once it says the run is over (None until then).

        Taken only while the plant is the topic's only writer, each known by name: a latched
        message of another node would end the run early (that intruder is reported by
        intruders()), and a writer's node name reaches the graph shortly after its endpoint
        (and its first message), so a writer not named yet is waited for."""
        if self._run_complete_received is None:
            return None
        self.check_guard()
        writers = self.get_publishers_info_by_topic(self._run_complete_topic)
        if self._run_complete_topic in self.guard.intruders or unnamed_endpoints(writers):
            return None
        return self._run_complete_received

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        with self._lock:
            for status in msg.status:
                self._statuses[status.name] = status

    def latest_status(self, name: str) -> dict[str, str] | None:
        """Key-values of the newest diagnostic status called ``name`` (None if none yet), as
        the graph's node in this observer's namespace names it ('arm1/plant: loop')."""
        with self._lock:
            status = self._statuses.get(self._status_prefix + name)
        if status is None:
            return None
        return {kv.key: kv.value for kv in status.values} | {
            '_message': status.message, '_level': status.level}

    def intruders(self) -> str:
        """'' or who publishes where they should not: seen in the graph by this observer,
        or reported on /diagnostics by a node of the graph."""
        self.check_guard()
        reports = [self.guard.describe()] if self.guard.intruders else []
        for name in LOOP_STATUSES:
            seen = (self.latest_status(name) or {}).get('intruders')
            if seen:
                reports.append(f"{name.split(':')[0]} reports {seen}")
        return '; '.join(reports)

    def published_counts(self) -> dict[str, int]:
        """Messages each node reports (on /diagnostics) to have published per stream so far.

        From the newest statuses: the plant's published samples, the trajectory's published
        setpoints, the controller's answered samples; a stream published on every n-th sample
        gets its share. Streams whose node has not reported are left out.
        """
        plant = self.latest_status(PLANT_LOOP) or {}
        trajectory = self.latest_status(TRAJECTORY_SETPOINTS) or {}
        controller = self.latest_status(CONTROLLER_LOOP) or {}
        node_counts = {
            'plant': int(plant['published']) if 'published' in plant else None,
            'trajectory': int(trajectory['published']) if 'published' in trajectory else None,
            'controller': int(controller['samples']) if 'samples' in controller else None}
        return {s.topic: s.expected(count) for s in self.streams
                if s.per_period and (count := node_counts.get(s.publisher)) is not None}

    def _say_ready(self) -> None:
        if any(self.counts[s.topic] for s in self.streams if s.per_period):  # started
            self._ready_timer.cancel()
            return
        if all(sub.get_publisher_count() > 0 for sub in self._plant_streams):
            self._progress_pub.publish(UInt64(data=0))

    def _handler(self, topic: str):
        def handle(msg) -> None:
            with self._lock:
                self.counts[topic] += 1
                count = self.counts[topic]
                if self._on_message is None:
                    self.messages[topic].append(msg)
            if self._on_message is not None:
                self._on_message(topic, msg)
            if topic == JOINT_STATES and count % RECORDER_PROGRESS_EVERY == 0:
                self._progress.data = count
                self._progress_pub.publish(self._progress)
        return handle

    def receive_time_ns(self) -> int:
        """Now on the graph's clock, ns, to stamp a received message with: simulated time
        in lock-step, else the wall clock (time.time_ns, which rclpy's ROS clock reads too,
        at a fraction of the cost of Clock.now())."""
        return self._clock_now().nanoseconds if self._sim_time else time.time_ns()

    def resolved_topic(self, topic: str) -> str:
        return self._stream_subs[topic].topic_name

    def missing_connections(self, include_start: bool = True) -> list[str]:
        """What is not connected yet: streams without a publisher, the plant's service."""
        missing = [s.topic for s in self.streams
                   if self._stream_subs[s.topic].get_publisher_count() < 1]
        if include_start and not self._start_client.service_is_ready():
            missing.append(self._start_client.srv_name)
        return missing

    def count(self, topic: str) -> int:
        with self._lock:
            return self.counts[topic]

    def samples_complete(self, samples: int) -> bool:
        """True once every per-period stream has delivered ``samples`` messages."""
        with self._lock:
            return all(self.counts[s.topic] >= s.expected(samples)
                       for s in self.streams if s.per_period)


def start_experiment(observer: ExperimentObserver, connect_timeout: float, settle: float,
                     alive: Callable[[], None] | None = None,
                     spinning: Sequence[str] = ()) -> None:
    """Wait until every stream and the plant's ~/start are connected, and each node of
    ``spinning`` (fully qualified names) runs its executor, settle, then start.

    A node's topics match as soon as it has built them, before its process has finished its
    start-up (scheduling, memory lock) and spins: in real time a controller or trajectory
    that does not spin yet leaves the first periods after ~/start unanswered. That a node
    answers its lifecycle ~/get_state shows it spins. The plant refuses ~/start until its
    own controller and trajectory links are matched; the request is repeated until it is
    accepted or ``connect_timeout`` runs out. An answer can be lost (rmw drops a response
    whose reader it has not matched yet, which on a loaded host can last): the plant's own
    transition to active, announced on its ~/transition_event, says that it started too.
    """
    # a plant that waits unconfigured (autostart false) is configured first: its streams
    # exist from then on
    wait_until(lambda: observer._start_client.service_is_ready(), connect_timeout,
               lambda: f'{observer._start_client.srv_name}: no such service after '
               f'{connect_timeout:g} s', alive=alive)
    bring_up(observer, observer.plant_name, 'inactive', connect_timeout, alive)
    wait_until(lambda: not observer.missing_connections(), connect_timeout,
               lambda: 'graph not connected after {:g} s; missing: {}'.format(
                   connect_timeout, ', '.join(observer.missing_connections())), alive=alive)
    for target in spinning:
        node_state(observer, target, connect_timeout, alive)
    time.sleep(settle)
    deadline = time.monotonic() + connect_timeout
    while True:
        response, resent = call_service(
            observer._start_client, Trigger.Request(), connect_timeout,
            lambda: 'plant did not answer ~/start', alive,
            settled=lambda: observer.transitions.reached(observer.plant_name, 'active'))
        # (an unanswered request sent again: the first may have started the plant)
        if response is None or response.success or (
                resent and response.message == ALREADY_STARTED):
            return
        if time.monotonic() > deadline:
            raise GraphTimeout(f'plant refused to start: {response.message}')
        time.sleep(settle / 4 + 0.01)
