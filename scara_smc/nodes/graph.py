"""The ROS graph around a node: who publishes on its inputs, and whether its writers have
matched every reader before its first sample."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Iterable

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rclpy.timer import Timer


def steady_clock() -> Clock:
    """Monotonic wall clock, for watchdogs that must run whatever /clock does."""
    return Clock(clock_type=ClockType.STEADY_TIME)


def graph_node_name(node: Node, name: str) -> str:
    """A graph_nodes.* value as a fully qualified node name: a relative name is in the
    namespace of ``node`` ('controller' -> '/ns/controller')."""
    if name.startswith('/'):
        return name
    return f"{node.get_namespace().rstrip('/')}/{name}"


# the node name of an endpoint whose node the graph does not know (yet)
_UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'


def endpoint_node_names(endpoints) -> set[str]:
    """Fully qualified node names of graph endpoints (TopicEndpointInfo), leaving out those
    whose node is not known (yet): a writer's or reader's node name reaches the graph shortly
    after the endpoint itself, and a killed process's endpoints lose theirs until their
    lease ends. (A bare DDS endpoint, with no ROS node, is therefore never named.)"""
    return {f"{e.node_namespace.rstrip('/')}/{e.node_name}" for e in endpoints
            if e.node_name != _UNKNOWN_NODE}


def unnamed_endpoints(endpoints) -> int:
    """How many graph endpoints (TopicEndpointInfo) have no node name yet (see
    endpoint_node_names)."""
    return sum(e.node_name == _UNKNOWN_NODE for e in endpoints)


def never_matched(writer, reader) -> str:
    """Why a reader with QoS ``reader`` can never be matched by a writer with QoS ``writer``
    ('' if it can): DDS matches only a reader that asks for no more than the writer offers,
    in reliability and durability. (The graph reports other endpoints' deadline and
    liveliness as unknown values, so those, which this package's writers never set, are not
    judged.)"""
    reasons = []
    if (reader.reliability == ReliabilityPolicy.RELIABLE
            and writer.reliability == ReliabilityPolicy.BEST_EFFORT):
        reasons.append('it asks for reliable delivery, the writer is best effort')
    if (reader.durability == DurabilityPolicy.TRANSIENT_LOCAL
            and writer.durability == DurabilityPolicy.VOLATILE):
        reasons.append('it asks for transient-local durability, the writer is volatile')
    return '; '.join(reasons)


@dataclass(frozen=True)
class Writers:
    """The nodes allowed to write on a topic: ``names`` and, with ``outside`` ('/arm1'), any
    node outside that namespace (/diagnostics, which the graphs of other namespaces share)."""

    names: frozenset[str]
    outside: str = ''

    def allow(self, name: str) -> bool:
        return name in self.names or (bool(self.outside)
                                      and not name.startswith(self.outside + '/'))

    def __str__(self) -> str:
        return ', '.join(sorted(self.names)) + (f', or a node outside {self.outside}'
                                               if self.outside else '')


# looks at the graph (InputGuard.check calls) a suspected second writer waits at most for
# its node name to reach the graph before it is reported without one
NAMING_CHECKS = 5


class InputGuard:
    """Watches who publishes on a node's inputs: ``expected`` maps a topic (as the node
    resolves it) to the fully qualified names of the nodes allowed to publish there.

    rclpy 7.1 tells a callback nothing about the writer of a message (MessageInfo has no
    publisher gid), so the graph is looked at instead, on a slow timer: a writer appears in
    the graph when DDS discovers it, before its first message can be taken.

    A name is all the graph says of a node: a second process started under an expected
    name (``-r __node:=controller``) looks like the first, and a killed node's writers keep
    its name until their lease ends, so two writers of one name are no proof. What only a
    second writer can do (answer a sample already answered: one writer delivers in order)
    is for the node to see and report with ``second_writer``; the guard names it once the
    graph has named every writer of the topic.
    """

    def __init__(self, node: Node, expected: dict[str, set[str] | Writers]) -> None:
        self._node = node
        self.expected: dict[str, Writers] = {}
        for topic, allowed in expected.items():
            self.expect(topic, allowed)
        self.intruders: dict[str, set[str]] = {}  # topic: node names, once seen (latched)
        self._suspected: dict[str, list] = {}  # topic: [evidence, checks since]

    def expect(self, topic: str, allowed: set[str] | Writers) -> None:
        """The writers allowed on ``topic`` from now on (a set of names, or Writers)."""
        self.expected[topic] = (allowed if isinstance(allowed, Writers)
                                else Writers(frozenset(allowed)))

    def writers(self, topic: str) -> dict[str, int]:
        """The writers on ``topic`` the graph shows, counted per node name; those of no
        known node (yet) under ''."""
        counts: dict[str, int] = {}
        for endpoint in self._node.get_publishers_info_by_topic(topic):
            name = next(iter(endpoint_node_names([endpoint])), '')
            counts[name] = counts.get(name, 0) + 1
        return counts

    def second_writer(self, topic: str, evidence: str) -> None:
        """What came on ``topic`` shows a writer besides the expected one (``evidence``:
        'sample 12 answered twice'): check() reports it, naming the topic's writers."""
        self._suspected.setdefault(topic, [evidence, 0])

    @property
    def suspected(self) -> bool:
        """A second writer was seen and is not reported yet."""
        return bool(self._suspected)

    def check(self) -> dict[str, set[str]]:
        """Topics with publishers that are not expected (new ones only), and latch them."""
        new = {}
        for topic, allowed in self.expected.items():
            found = self.writers(topic)
            foreign = {name for name in found if name and not allowed.allow(name)} - (
                self.intruders.get(topic, set()))
            if not foreign and topic in self._suspected:
                evidence = self._suspected[topic]
                evidence[1] += 1
                if '' in found and evidence[1] < NAMING_CHECKS:
                    continue  # the graph may name the other writer at the next look
                foreign = {self._second_writer_label(found, evidence[0])}
            if foreign:
                self._suspected.pop(topic, None)
                new[topic] = foreign
                self.intruders.setdefault(topic, set()).update(foreign)
        return new

    @staticmethod
    def _second_writer_label(found: dict[str, int], evidence: str) -> str:
        """'a second writer (sample 12 answered twice; the graph shows 2 writers named
        /controller)'."""
        shown = ', '.join(f"{count} writer{'s' * (count > 1)} "
                          + (f'named {name}' if name else 'of no known node')
                          for name, count in sorted(found.items()))
        return f"a second writer ({evidence}; the graph shows {shown or 'no writer'})"

    def describe(self, intruders: dict[str, set[str]] | None = None) -> str:
        """'/rogue publishes on /joint_commands (expected: /controller)', and for a node of
        another name, which parameter names the graph's nodes (a node renamed with
        ``-r __node:=NAME`` needs it on every node)."""
        found = intruders or self.intruders
        text = '; '.join(f"{', '.join(sorted(names))} publishes on {topic} (expected: "
                         f'{self.expected[topic]})' for topic, names in sorted(found.items()))
        if any(not name.startswith('a second writer') for names in found.values()
               for name in names):
            text += ('; if that is the graph\'s own node under another name, set '
                     'graph_nodes.<plant|trajectory|controller>:=NAME on every node')
        return text


class MatchGate:
    """Holds a node's first per-period message until its writers have matched every reader.

    DDS matching is per side: a subscriber may see a publisher (and report itself connected)
    before that publisher has matched the subscriber, and a volatile sample written in that
    gap never reaches it. So before its first sample a node waits until each of its writers
    has matched at least as many subscriptions as the ROS graph shows on that topic and
    until every node of ``required`` (fully qualified names: a recorder, the trajectory's
    controller) is among them: a reader this node has not yet discovered is not counted by
    the graph either. Once open, the gate stays open (later subscribers get what comes after
    they join). ``optional`` writers (markers: a recorder may leave them out) only wait for
    the readers the graph already shows. A gate closed for ``report_after`` s logs once what
    it waits for. A reader whose QoS can never match the writer's (a transient-local
    subscriber to a volatile topic) is not waited for: it is named in the log, once. Its
    node's name may reach the graph seconds after the reader itself (DDS repairs a lost
    discovery sample at its next heartbeat), so while such a reader has no name the gate
    keeps looking, every ``naming_interval`` s for ``report_after`` s after it opens, and
    then logs it as a reader of no known node.
    ``holdup``, looked at once the writers have matched, names anything else the first
    sample waits for ('' for nothing): a match seen from the writer's side is not yet one
    seen from the reader's, which only the reader can tell (PlantNode waits for its
    recorder to say so).
    """

    def __init__(self, node: Node, publishers: list, required: Iterable[str] = (),
                 poll_interval: float = 0.01, optional: Iterable = (),
                 report_after: float = 5.0, holdup: Callable[[], str] | None = None,
                 naming_interval: float = 0.1) -> None:
        self._node = node
        self._holdup = holdup or (lambda: '')
        self._publishers = publishers
        self._optional = list(optional)
        self._required = {name for name in required if name}
        self._poll_interval = poll_interval
        self._report_at: float | None = None
        self._report_after = report_after
        self._open = False
        self._timer: Timer | None = None
        self._waiting: list[Callable[[], None]] = []
        self._ignored: set[tuple[str, str]] = set()  # (topic, reader) named in the log
        # topic -> (count, reason) of the never-matching readers whose node has no name yet
        self._unnamed: dict[str, tuple[int, str]] = {}
        self._naming_interval = naming_interval
        self._naming_timer: Timer | None = None
        self._naming_until = math.inf

    @property
    def opened(self) -> bool:
        """True once the gate has opened (no look at the graph)."""
        return self._open

    def require(self, required: Iterable[str]) -> None:
        """Readers to wait for from now on (before the gate opens)."""
        self._required = {name for name in required if name}

    def is_open(self) -> bool:
        if not self._open:
            self._open = (all(self._matched(p) for p in self._publishers)
                          and all(self._matched(p, required=False) for p in self._optional)
                          and not self._holdup())
        return self._open

    def _readers(self, publisher) -> list:
        """The graph's readers of ``publisher``'s topic that it can ever match (naming in
        the log, once, those it never can)."""
        readers = []
        topic = publisher.topic_name
        unnamed, unnamed_reason = 0, ''
        for info in self._node.get_subscriptions_info_by_topic(topic):
            reason = never_matched(publisher.qos_profile, info.qos_profile)
            if not reason:
                readers.append(info)
            elif not (names := endpoint_node_names([info])):
                unnamed, unnamed_reason = unnamed + 1, reason
            elif (topic, name := next(iter(names))) not in self._ignored:
                self._ignored.add((topic, name))
                self._log_ignored(name, topic, reason)
        if unnamed:
            self._unnamed[topic] = (unnamed, unnamed_reason)
        else:
            self._unnamed.pop(topic, None)
        return readers

    def _log_ignored(self, reader: str, topic: str, reason: str) -> None:
        self._node.get_logger().warning(f'not waiting for {reader} on {topic}: its QoS can '
                                        f"never match this writer's ({reason})")

    def _name_unnamed(self) -> None:
        """Once open: look again for the names of never-matching readers that had none,
        until each has one or ``report_after`` s have passed (then log them unnamed)."""
        for publisher in self._publishers + self._optional:
            self._readers(publisher)
        if self._unnamed and time.monotonic() < self._naming_until:
            return
        for topic, (count, reason) in sorted(self._unnamed.items()):
            self._log_ignored(f'{count} reader(s) of no known node', topic, reason)
        self._unnamed.clear()
        if self._naming_timer is not None:
            self._naming_timer.cancel()
            self._node.destroy_timer(self._naming_timer)
            self._naming_timer = None

    def _opened(self) -> None:
        """The gate has just opened: keep looking for the unnamed readers' names."""
        if self._unnamed and self._naming_timer is None:
            self._naming_until = time.monotonic() + self._report_after
            self._naming_timer = self._node.create_timer(
                self._naming_interval, self._name_unnamed, clock=steady_clock())

    def _matched(self, publisher, required: bool = True) -> bool:
        readers = self._readers(publisher)
        if required and self._required - endpoint_node_names(readers):
            return False
        return publisher.get_subscription_count() >= len(readers)

    def waiting_for(self) -> list[str]:
        """'/controller on /setpoint/pose', ...: the required readers not in the graph yet
        (or, once the writers have matched, what ``holdup`` names)."""
        missing = [f'{name} on {publisher.topic_name}' for publisher in self._publishers
                   for name in sorted(self._required - endpoint_node_names(
                       self._node.get_subscriptions_info_by_topic(publisher.topic_name)))]
        if missing or not all(self._matched(p) for p in self._publishers):
            return missing
        return [held for held in (self._holdup(),) if held]

    def when_open(self, callback: Callable[[], None]) -> None:
        """Call ``callback`` now if the gate is open, else as soon as it opens."""
        if self.is_open():
            self._opened()
            callback()
            return
        self._waiting.append(callback)
        if self._timer is None:
            self._timer = self._node.create_timer(self._poll_interval, self._poll,
                                                  clock=steady_clock())

    def _poll(self) -> None:
        now = time.monotonic()
        if self._report_at is None:
            self._report_at = now + self._report_after
        if not self.is_open():
            if now >= self._report_at and (missing := self.waiting_for()):
                self._node.get_logger().info('holding the first sample until these read '
                                             'it: ' + ', '.join(missing))
                self._report_at = math.inf
            return
        if self._timer is not None:
            self._timer.cancel()
            self._node.destroy_timer(self._timer)
            self._timer = None
        self._opened()
        waiting, self._waiting = self._waiting, []
        for callback in waiting:
            callback()


def service_clients(node, service: str, exclude: str = '') -> list[str]:
    """Fully qualified names of the nodes on the graph with a client of ``service`` (a
    resolved name), but ``exclude``: who may call it (rclpy hands a service callback no
    request header, so the sender of one request is not known). A node that leaves while
    it is asked is left out."""
    names = []
    for name, namespace in node.get_node_names_and_namespaces():
        full = f"{namespace.rstrip('/')}/{name}"
        if full == exclude:
            continue
        try:
            clients = node.get_client_names_and_types_by_node(name, namespace)
        except Exception:  # noqa: BLE001 (rclpy's NodeNameNonExistentError: gone meanwhile)
            continue
        if any(client == service for client, _ in clients):
            names.append(full)
    return sorted(names)


