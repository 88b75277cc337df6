"""When the plant may start: its graph connected (the controller and the trajectory matched
on every topic of the loop), and autostart once it has been for start_settle_time."""
from __future__ import annotations

import time
from typing import Callable

from rclpy.node import Node
from rclpy.timer import Timer

from scara_smc.names import SETPOINT_POSE, SETPOINT_TWIST
from scara_smc.nodes.graph import endpoint_node_names


def plant_missing_links(node, command_topic: str, state_topic: str,
                        clock_topic: str | None) -> list[str]:
    """What a plant (``node``) still waits for before it can start: a controller (a publisher
    of ``command_topic``) subscribed to the joint states and to both setpoint topics, and a
    publisher of each setpoint topic (the trajectory), in lock-step subscribed to
    ``clock_topic`` (a trajectory that missed the first clock would never publish, and the
    run would wait for a command), all by their resolved (remapped) names. Another
    subscriber of those topics (a recorder) does not stand in for the controller."""
    controllers = endpoint_node_names(node.get_publishers_info_by_topic(command_topic))
    if not controllers:
        return [f'a publisher on {command_topic} (the controller)']
    missing = []
    setpoints = [node.resolve_topic_name(t) for t in (SETPOINT_POSE, SETPOINT_TWIST)]
    for topic in (state_topic, *setpoints):
        if not controllers & endpoint_node_names(node.get_subscriptions_info_by_topic(topic)):
            missing.append(f"{' or '.join(sorted(controllers))} subscribed to {topic}")
    for topic in setpoints:
        if node.count_publishers(topic) < 1:  # count_*() apply no remap rules
            missing.append(f'a publisher on {topic} (the trajectory)')
    trajectories = endpoint_node_names(node.get_publishers_info_by_topic(setpoints[0]))
    if clock_topic and trajectories and not trajectories & endpoint_node_names(
            node.get_subscriptions_info_by_topic(clock_topic)):
        missing.append(f"{' or '.join(sorted(trajectories))} subscribed to {clock_topic}")
    return missing


class ConnectedStart:
    """autostart of a node that starts once its graph is connected: every ``poll_s`` of
    wall time, while enabled, ``missing()`` is asked what is not connected yet (logged at
    most once a second through ``events``); once nothing has been missing for ``settle_s``,
    ``start()`` is called (it disables this, or is called again at the next poll)."""

    def __init__(self, node: Node, missing: Callable[[], list[str]], start: Callable[[], object],
                 settle_s: float, poll_s: float, events, clock) -> None:
        self._node, self._missing, self._start = node, missing, start
        self._settle, self._poll, self._events, self._clock = settle_s, poll_s, events, clock
        self._timer: Timer | None = None
        self._ready_since: float | None = None

    @property
    def enabled(self) -> bool:
        return self._timer is not None

    def enable(self, on: bool) -> None:
        if on and self._timer is None:
            self._timer = self._node.create_timer(self._poll, self._check, clock=self._clock)
        elif not on and self._timer is not None:
            self._timer.cancel()
            self._node.destroy_timer(self._timer)
            self._timer = None

    def stop(self) -> None:
        """Started: no more polls (from within a poll's own callback too: the timer is
        only cancelled, and goes with the node's run)."""
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None

    def _check(self) -> None:
        missing = self._missing()
        if missing:
            self._events('info', 'waiting', 'waiting to start for ' + ', '.join(missing))
            self._ready_since = None
            return
        now = time.monotonic()
        if self._ready_since is None:
            self._ready_since = now
        if now - self._ready_since >= self._settle:
            self._start()
