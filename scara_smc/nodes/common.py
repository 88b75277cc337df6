"""What every scara_smc node shares: parameter declaration from the definitions, QoS, topic
names, stamps and diagnostics (the process around the nodes: runtime.py)."""
from __future__ import annotations

import array
import math
import time
from typing import Any, Callable, Iterable

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Header

from scara_smc import parameters
from scara_smc.parameters import ParameterDefinition, ParameterError

# Topic names, relative so that a namespace or a remap moves the whole graph; a name
# '<node>/...' is that node's private topic (published as '~/...', see private()).
JOINT_STATES = 'joint_states'
TRUE_JOINT_STATES = 'plant/true_joint_states'
SETPOINT_POSE = 'setpoint/pose'
SETPOINT_TWIST = 'setpoint/twist'
JOINT_COMMANDS = 'joint_commands'
EFFORT_CONTROLLER_COMMANDS = 'effort_controller/commands'
FORCE = 'controller/force'
SLIDING_SURFACE = 'controller/sliding_surface'
TRACKING_ERROR = 'controller/tracking_error'
CLOCK = '/clock'
DIAGNOSTICS = '/diagnostics'
ROBOT_DESCRIPTION = 'robot_description'
PLANT_MARKERS = 'plant/markers'
TRAJECTORY_MARKERS = 'trajectory/markers'

COMMAND_TOPICS = {'joint_state': JOINT_COMMANDS,
                  'float64_multi_array': EFFORT_CONTROLLER_COMMANDS}


def private(topic: str) -> str:
    """The node's own name for one of its topics above: 'plant/true_joint_states' ->
    '~/true_joint_states', so that the topic follows the node when it is renamed
    (``-r __node:=arm``: /arm/true_joint_states). The names above are what the others
    subscribe to with the default node names."""
    return '~/' + topic.split('/', 1)[1]


_ROS_TYPES = {
    'double': ParameterType.PARAMETER_DOUBLE, 'int': ParameterType.PARAMETER_INTEGER,
    'bool': ParameterType.PARAMETER_BOOL, 'string': ParameterType.PARAMETER_STRING,
    'double_array': ParameterType.PARAMETER_DOUBLE_ARRAY,
    'int_array': ParameterType.PARAMETER_INTEGER_ARRAY,
    'string_array': ParameterType.PARAMETER_STRING_ARRAY,
}


# Samples a real-time writer keeps for a subscriber that falls behind.
REAL_TIME_HISTORY_DEPTH = 1000
# Samples a lock-step writer keeps for a subscriber that falls behind.
LOCK_STEP_HISTORY_DEPTH = 5000
# lock_step: the plant waits while the recorder it was told of (required_subscriber) reports
# more than this many joint states fewer than published (on <recorder>/progress), and the
# recorder reports every RECORDER_PROGRESS_EVERY joint states.
RECORDER_MAX_LAG = 1000
RECORDER_PROGRESS_EVERY = 100
RECORDER_PROGRESS = 'progress'  # the recorder's ~/progress, std_msgs/UInt64


def stream_qos(time_mode: str) -> QoSProfile:
    """QoS of the per-period topics: reliable, volatile, KEEP_LAST.

    A writer never waits for a subscriber: once its history is full, the oldest sample is
    overwritten, so a subscriber that stalls (a suspended ``ros2 topic echo``, a node that
    never takes its messages) can only lose samples itself; it cannot block or fail the
    loop. The graph's own subscribers lose nothing for other reasons: in lock-step the
    controller answers every sample before the next, and the plant waits for the recorder
    (RECORDER_MAX_LAG, well inside LOCK_STEP_HISTORY_DEPTH). In real time a second of
    history (REAL_TIME_HISTORY_DEPTH) lets a recorder catch up after the stalls of a shared
    host (tens of ms). Volatile: the graph starts only when every endpoint is matched.
    """
    depth = LOCK_STEP_HISTORY_DEPTH if time_mode == 'lock_step' else REAL_TIME_HISTORY_DEPTH
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def recorder_qos() -> QoSProfile:
    """QoS of a recorder's subscriptions to the per-period topics: reliable and KEEP_ALL,
    so that what was delivered stays until it is taken, however far the recorder falls
    behind (the writers' histories, stream_qos, bound how far that may be)."""
    return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


PROGRESS_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
# robot_description as robot_state_publisher offers it: the last message kept for late joiners
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
# markers come every marker_period_samples: 100 of them outlast the lock-step recorder's
# largest lag (RECORDER_MAX_LAG samples)
MARKER_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
DIAGNOSTICS_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def steady_clock() -> Clock:
    """Monotonic wall clock, for watchdogs that must run whatever /clock does."""
    return Clock(clock_type=ClockType.STEADY_TIME)


# --- stamps ------------------------------------------------------------------------------

def period_ns(period: float) -> int:
    """Sample period in integer nanoseconds (stamps are exact multiples of it)."""
    return round(period * 1e9)


def to_time(ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def to_ns(stamp: Time) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


# --- parameters --------------------------------------------------------------------------

def _descriptor(definition: ParameterDefinition, dynamic: bool) -> ParameterDescriptor:
    descriptor = ParameterDescriptor(
        name=definition.name, description=' '.join(definition.description.split()),
        additional_constraints='allowed: ' + definition.allowed(),
        read_only=definition.read_only and not dynamic)
    if dynamic:
        descriptor.dynamic_typing = True
        return descriptor
    descriptor.type = _ROS_TYPES[definition.type]
    bounds = definition.range()
    if bounds is not None and definition.type == 'double':
        descriptor.floating_point_range = [
            FloatingPointRange(from_value=float(bounds[0]), to_value=float(bounds[1]))]
    elif bounds is not None and definition.type == 'int':
        descriptor.integer_range = [
            IntegerRange(from_value=int(bounds[0]), to_value=int(bounds[1]), step=1)]
    return descriptor


def plain(value: Any) -> Any:
    """Parameter value with arrays as lists (rclpy may hand out array.array)."""
    return list(value) if isinstance(value, (array.array, tuple)) else value


def declare_node_parameters(node: Node, kind: str) -> dict[str, Any]:
    """Declare the parameters of node ``kind`` from the definitions and return their values.

    Defaults come from the package's config/scara_smc.yaml (``/**`` and the ``kind`` section);
    --params-file and -p overrides apply on top, as usual in ROS. Every value is checked
    against its definition before it is used (ParameterError names the first bad one); then
    each parameter gets its typed, ranged, descriptor (read_only as defined).
    """
    sections = parameters.read_parameter_file(
        parameters.share_path(parameters.DEFAULT_PARAMETER_FILE))
    defaults = {**sections.get('/**', {}), **sections.get(kind, {})}
    declared = parameters.definitions_for(kind)
    for name, definition in declared.items():
        if name not in defaults:
            raise ParameterError(f"parameter '{name}': no default in the package's parameter file")
        node.declare_parameter(name, defaults[name], _descriptor(definition, dynamic=True))
    values = {name: plain(node.get_parameter(name).value) for name in declared}
    parameters.check_values(kind, values)
    for name, definition in declared.items():
        node.set_descriptor(name, _descriptor(definition, dynamic=False))
    node.parameter_values = values  # what the process runtime checks its scheduling against
    return values


def check_parameter_changes(kind: str, current: dict[str, Any],
                            changes: Iterable[Parameter]) -> SetParametersResult:
    """on-set-parameters check: the ``current`` values with the changes, as at start
    (parameters.check_values: definitions, then rules)."""
    declared = parameters.definitions_for(kind)
    changed = {c.name: plain(c.value) for c in changes if c.name in declared}
    try:
        parameters.check_values(kind, {**current, **changed})
    except ParameterError as error:
        return SetParametersResult(successful=False, reason=str(error))
    return SetParametersResult(successful=True)


# --- diagnostics -------------------------------------------------------------------------

def diagnostic_array(stamp: Time,
                     statuses: Iterable[tuple[str, int, str, dict]]) -> DiagnosticArray:
    """DiagnosticArray of (name, level, message, key-values) statuses."""
    return DiagnosticArray(header=Header(stamp=stamp), status=[
        DiagnosticStatus(level=level, name=name, message=message, hardware_id='scara_smc',
                         values=[KeyValue(key=k, value=_text(v)) for k, v in values.items()])
        for name, level, message, values in statuses])


def _text(value: Any) -> str:
    return f'{value:.6g}' if isinstance(value, float) else str(value)


OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def scheduling_status(node: Node, kind: str) -> tuple[str, int, str, dict]:
    """The '<kind>: scheduling' status: what the node's process got from the kernel (set by
    the runtime as ``node.scheduling``), WARN when a request was refused."""
    outcome = getattr(node, 'scheduling', None)
    if outcome is None:
        return (f'{kind}: scheduling', WARN, 'not applied', {})
    values = outcome.as_dict()
    return (f'{kind}: scheduling', WARN if outcome.refused else OK,
            outcome.describe()
            + (' (refused: ' + values['refused'] + ')' if outcome.refused else ''), values)


def apply_time_mode(node: Node, time_mode: str) -> None:
    """lock_step runs every node on simulated time from /clock; real_time on the wall clock.

    A ``use_sim_time`` given on the command line or in a file that says otherwise is not
    applied, and the node says so."""
    sim_time = time_mode == 'lock_step'
    given = node._parameter_overrides.get('use_sim_time')  # rclpy keeps no other record
    if given is not None and given.value != sim_time:
        source = "the plant's /clock" if sim_time else 'the wall clock'
        node.get_logger().warning(
            f'use_sim_time:={str(given.value).lower()} is not applied: time_mode {time_mode} '
            f'runs on {source} (use_sim_time {str(sim_time).lower()})')
    node.set_parameters([Parameter('use_sim_time', value=sim_time)])

    def refuse(changes):
        if any(change.name == 'use_sim_time' for change in changes):
            return SetParametersResult(successful=False, reason=(
                f'use_sim_time follows time_mode ({time_mode}) and cannot be changed'))
        return SetParametersResult(successful=True)
    node.add_on_set_parameters_callback(refuse)


# --- publishers the graph expects ----------------------------------------------------------

def graph_node_name(node: Node, name: str) -> str:
    """A graph_nodes.* value as a fully qualified node name: a relative name is in the
    namespace of ``node`` ('controller' -> '/ns/controller')."""
    if name.startswith('/'):
        return name
    return f"{node.get_namespace().rstrip('/')}/{name}"


def endpoint_node_names(endpoints) -> set[str]:
    """Fully qualified node names of graph endpoints (TopicEndpointInfo), leaving out those
    whose node is not known (yet): a writer's or reader's node name reaches the graph shortly
    after the endpoint itself, and a killed process's endpoints lose theirs until their
    lease ends. (A bare DDS endpoint, with no ROS node, is therefore never named.)"""
    return {f"{e.node_namespace.rstrip('/')}/{e.node_name}" for e in endpoints
            if e.node_name != '_NODE_NAME_UNKNOWN_'}


class InputGuard:
    """Watches who publishes on a node's inputs: ``expected`` maps a topic (as the node
    resolves it) to the fully qualified names of the nodes allowed to publish there.

    rclpy 7.1 tells a callback nothing about the writer of a message (MessageInfo has no
    publisher gid), so the graph is looked at instead, on a slow timer: a writer appears in
    the graph when DDS discovers it, before its first message can be taken."""

    def __init__(self, node: Node, expected: dict[str, set[str]]) -> None:
        self._node = node
        self.expected = expected
        self.intruders: dict[str, set[str]] = {}  # topic: node names, once seen (latched)

    def _publishers(self, topic: str) -> set[str]:
        return endpoint_node_names(self._node.get_publishers_info_by_topic(topic))

    def check(self) -> dict[str, set[str]]:
        """Topics with publishers that are not expected (new ones only), and latch them."""
        new = {}
        for topic, allowed in self.expected.items():
            found = self._publishers(topic)
            foreign = found - allowed - self.intruders.get(topic, set())
            if foreign:
                new[topic] = foreign
                self.intruders.setdefault(topic, set()).update(foreign)
        return new

    def describe(self, intruders: dict[str, set[str]] | None = None) -> str:
        """'/rogue publishes on /joint_commands (expected: /controller)'."""
        return '; '.join(f"{', '.join(sorted(names))} publishes on {topic} (expected: "
                         f"{', '.join(sorted(self.expected[topic]))})"
                         for topic, names in sorted((intruders or self.intruders).items()))


class RateLimitedLog:
    """Logs each kind of loop event at most once per ``interval`` s and counts the rest.

    rclpy's logger inspects the caller's frame on every call, throttled or not (about
    0.2-0.3 ms here): called from a 1 kHz loop it would itself make the periods late that
    the watchdogs then report. The check here costs a dictionary lookup. ``flush()`` (from a
    node's slow timer) logs the newest message held back once its interval has passed, so
    the last event of a burst is never lost.
    """

    def __init__(self, logger, interval: float = 1.0) -> None:
        self._logger = logger
        self._interval = interval
        self._last: dict[str, float] = {}
        self._held: dict[str, tuple[int, str, str]] = {}  # event: count, severity, message

    def __call__(self, severity: str, event: str, message: str) -> None:
        """Log ``message`` (``severity``: info, warning, error) unless ``event`` was logged
        less than ``interval`` s ago; a later message says how many were held back."""
        now = time.monotonic()
        if now - self._last.get(event, -math.inf) < self._interval:
            count = self._held.get(event, (0, '', ''))[0]
            self._held[event] = (count + 1, severity, message)
            return
        self._emit(now, severity, event, message, self._held.pop(event, (0,))[0])

    def forget(self, event: str) -> None:
        """Drop what is held back of ``event`` (it no longer holds: 'waiting' once started)."""
        self._held.pop(event, None)

    def flush(self) -> None:
        """Log the newest held-back message of each event whose interval has passed."""
        now = time.monotonic()
        for event in [e for e in self._held if now - self._last[e] >= self._interval]:
            count, severity, message = self._held.pop(event)
            self._emit(now, severity, event, message, count - 1)

    def _emit(self, now: float, severity: str, event: str, message: str, held: int) -> None:
        self._last[event] = now
        text = message + (f' ({held} more since the last such message)' if held else '')
        # one call site per severity: rclpy refuses two severities from the same line
        if severity == 'info':
            self._logger.info(text)
        elif severity == 'warning':
            self._logger.warning(text)
        else:
            self._logger.error(text)


class MessageError(ValueError):
    """A received message cannot be used; the text says why."""


def ordered_joint_values(names: Iterable[str], values: Iterable[float],
                         joint_names: list[str], field: str) -> tuple[float, float]:
    """The values of a JointState field in ``joint_names`` order; MessageError if unusable."""
    names, values = list(names), list(values)
    if len(values) != len(names):
        raise MessageError(f'{len(names)} names but {len(values)} {field} values')
    if any(names.count(joint) > 1 for joint in joint_names):
        raise MessageError(f'joint names {names} repeat a joint')
    try:
        ordered = tuple(values[names.index(joint)] for joint in joint_names)
    except ValueError:
        raise MessageError(f'joint names {names} do not contain {joint_names}') from None
    if not all(math.isfinite(v) for v in ordered):
        raise MessageError(f'non-finite {field}: {ordered}')
    return ordered


class MatchGate:
    """Holds a node's first per-period message until its writers have matched every reader.

    DDS matching is per side: a subscriber may see a publisher (and report itself connected)
    before that publisher has matched the subscriber, and a volatile sample written in that
    gap never reaches it. So before its first sample a node waits until each of its writers
    has matched at least as many subscriptions as the ROS graph shows on that topic and, if
    ``required_subscriber`` names a node (a recorder), until that node is among them. Once
    open, the gate stays open (later subscribers get what comes after they join).
    ``optional`` writers (markers: a recorder may leave them out) only wait for the readers
    the graph already shows.
    """

    def __init__(self, node: Node, publishers: list, required_subscriber: str = '',
                 poll_interval: float = 0.01, optional: list = ()) -> None:
        self._node = node
        self._publishers = publishers
        self._optional = list(optional)
        self._required = required_subscriber
        self._poll_interval = poll_interval
        self._open = False
        self._timer = None
        self._waiting: list[Callable[[], None]] = []

    def is_open(self) -> bool:
        if not self._open:
            self._open = (all(self._matched(p) for p in self._publishers)
                          and all(self._matched(p, required=False) for p in self._optional))
        return self._open

    def _matched(self, publisher, required: bool = True) -> bool:
        readers = self._node.get_subscriptions_info_by_topic(publisher.topic_name)
        if required and self._required and self._required not in endpoint_node_names(readers):
            return False
        return publisher.get_subscription_count() >= len(readers)

    def when_open(self, callback: Callable[[], None]) -> None:
        """Call ``callback`` now if the gate is open, else as soon as it opens."""
        if self.is_open():
            callback()
            return
        self._waiting.append(callback)
        if self._timer is None:
            self._timer = self._node.create_timer(self._poll_interval, self._poll,
                                                  clock=steady_clock())

    def _poll(self) -> None:
        if self.is_open():
            self._timer.cancel()
            self._node.destroy_timer(self._timer)
            self._timer = None
            waiting, self._waiting = self._waiting, []
            for callback in waiting:
                callback()


def checked_setpoint(frame_id: str, expected_frame: str, x: float, y: float) -> tuple[float, float]:
    """A setpoint vector in the expected frame with finite values; MessageError otherwise."""
    if frame_id != expected_frame:
        raise MessageError(f"setpoint in frame '{frame_id}', expected '{expected_frame}'")
    if not (math.isfinite(x) and math.isfinite(y)):
        raise MessageError(f'non-finite setpoint ({x}, {y})')
    return (x, y)
