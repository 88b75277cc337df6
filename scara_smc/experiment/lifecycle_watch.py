"""The lifecycle of the run's nodes as the experiment drives and watches it: each node's
transitions (its ~/transition_event), those the run did not request (with who may have
asked), and a node's state read or changed through its lifecycle services."""
from __future__ import annotations

import functools
import threading
from typing import Callable, Sequence

from lifecycle_msgs.msg import State, TransitionEvent
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from scara_smc.experiment.graph_calls import (
    GraphTimeout,
    call_node_service,
    wait_until,
)
from scara_smc.nodes.graph import (
    service_clients,
)
from scara_smc.nodes.streams import (  # noqa: F401 (the observer's streams, as before)
    Stream,
    experiment_streams,
    recorded_streams,
)

# The states a transition that a run never makes goes through (rcl's events name no
# transition, only the states): deactivate, cleanup and shutdown, and an error
REQUESTER_WAIT = 5.0  # s


_FOREIGN_STATES = {State.TRANSITION_STATE_DEACTIVATING: 'deactivate',
                   State.TRANSITION_STATE_CLEANINGUP: 'cleanup',
                   State.TRANSITION_STATE_SHUTTINGDOWN: 'shutdown',
                   State.TRANSITION_STATE_ERRORPROCESSING: 'an error',
                   State.PRIMARY_STATE_FINALIZED: 'shutdown'}


class TransitionWatch:
    """The standard ``~/transition_event`` of each of the run's lifecycle nodes: a transition
    that the run does not make itself (configure and activate) is foreign, whoever asked
    for it. Events are taken from ``watch()`` on; before it, a node started by hand may
    have configured itself."""

    def __init__(self, node: Node, targets: Sequence[str]) -> None:
        self._node = node
        self._lock = threading.Lock()
        self._watching = False
        self._foreign: list[tuple[str, str]] = []  # (node, what it did)
        self.events: list[tuple[str, str, str]] = []  # (node, start state, goal state)
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self._subs = {target: node.create_subscription(
            TransitionEvent, f"{target.rstrip('/')}/transition_event",
            functools.partial(self._on_event, target), qos)
            for target in targets}

    def unmatched(self) -> list[str]:
        """The nodes whose transition events this watch does not receive yet."""
        return [target for target, sub in self._subs.items() if sub.get_publisher_count() < 1]

    def watch(self) -> None:
        """From now on, a transition the run did not make is foreign."""
        with self._lock:
            self._watching = True

    def _on_event(self, target: str, msg: TransitionEvent) -> None:
        start, goal = msg.start_state.label, msg.goal_state.label
        transition = _FOREIGN_STATES.get(msg.goal_state.id)
        with self._lock:
            self.events.append((target, start, goal))
            # (once per transition: its start, not its completion too)
            if transition is not None and self._watching and not any(
                    seen == target for seen, _ in self._foreign):
                self._foreign.append((target, f'{target}: {transition} ({start} -> {goal}), '
                                      'which this run did not request'))

    def _requesters(self, target: str) -> str:
        """The nodes other than this one with a client of ``target``'s ~/change_state (the
        event does not say who asked; the node's log says what it knows). A requester's
        name may reach this process's graph after its request: looked for up to
        REQUESTER_WAIT s."""
        service = f"{target.rstrip('/')}/change_state"
        names: list[str] = []

        def found() -> bool:
            names[:] = service_clients(self._node, service,
                                       self._node.get_fully_qualified_name())
            return bool(names)
        try:
            wait_until(found, REQUESTER_WAIT, lambda: '', poll=0.05)
        except GraphTimeout:
            return f'no other client of {service} on the graph'
        return 'clients of ' + service + ': ' + ', '.join(names)

    def reached(self, target: str, goal: str) -> bool:
        """Whether ``target`` has announced a transition ending in state ``goal`` (a label:
        'active') since this watch matched its events."""
        with self._lock:
            return any(node == target and reached == goal for node, _, reached in self.events)

    def seen_foreign(self, wait: float = 0.0) -> bool:
        """Whether a foreign transition has been seen, waiting up to ``wait`` s for one."""
        def seen() -> bool:
            with self._lock:
                return bool(self._foreign)
        try:
            wait_until(seen, wait, lambda: '', poll=0.05)
        except GraphTimeout:
            return False
        return True

    def foreign(self) -> list[str]:
        """One line per foreign transition seen so far, with who may have asked for it."""
        with self._lock:
            found = list(self._foreign)
        return [f'{line} ({self._requesters(target)})' for target, line in found]


def node_state(node: Node, target: str, timeout: float,
               alive: Callable[[], None] | None = None) -> str:
    """The lifecycle state of node ``target`` (a fully qualified name): 'unconfigured',
    'inactive', 'active', ... (``node`` spun by another thread)."""
    from lifecycle_msgs.srv import GetState
    return call_node_service(node, GetState, target, 'get_state', GetState.Request(), timeout,
                         alive).current_state.label


def change_node_state(node: Node, target: str, transition: str, timeout: float,
                      alive: Callable[[], None] | None = None) -> bool:
    """Ask node ``target`` for ``transition`` ('configure', 'activate', ...) through its
    ~/change_state; whether it succeeded."""
    from lifecycle_msgs.srv import ChangeState
    request = ChangeState.Request()
    request.transition.label = transition
    return call_node_service(node, ChangeState, target, 'change_state', request, timeout,
                         alive).success


def bring_up(node: Node, target: str, goal: str, timeout: float,
             alive: Callable[[], None] | None = None) -> None:
    """Drive node ``target`` to ``goal`` ('inactive': configured, or 'active') through the
    standard transitions, as a lifecycle manager does; GraphTimeout when a transition is
    refused (the node's log says why) or the node does not answer."""
    path = {'unconfigured': 'configure', 'inactive': 'activate'}
    for _ in range(len(path) + 1):
        state = node_state(node, target, timeout, alive)
        if state == goal or (goal == 'inactive' and state == 'active'):
            return
        transition = path.get(state)
        if transition is None:
            raise GraphTimeout(f'{target} is {state}: it cannot be brought to {goal}')
        # a request sent again after a lost answer is refused once carried out: the state
        # read again says
        if not change_node_state(node, target, transition, timeout, alive) and \
                node_state(node, target, timeout, alive) == state:
            raise GraphTimeout(f'{target} refused {transition} (in {state}; its log says why)')
    raise GraphTimeout(f'{target} did not reach {goal}')
