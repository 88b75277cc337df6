"""What the nodes report: /diagnostics statuses and rate-limited log lines from the loop."""
from __future__ import annotations

import math
import time
from typing import Any, Callable, Iterable

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from std_msgs.msg import Header

from scara_smc.names import SCHEDULING_TASK, status_name


def diagnostic_array(node: Node, stamp: Time,
                     statuses: Iterable[tuple[str, int, str, dict]]) -> DiagnosticArray:
    """DiagnosticArray of ``node``'s (task, level, message, key-values) statuses: each named
    status_name(node's fully qualified name, task), its hardware_id that name ('/arm1/plant'),
    so that the instances of several graphs in one domain are told apart."""
    node_name = node.get_fully_qualified_name()
    return DiagnosticArray(header=Header(stamp=stamp), status=[
        DiagnosticStatus(level=level, name=status_name(node_name, task), message=message,
                         hardware_id=node_name,
                         values=[KeyValue(key=k, value=_text(v)) for k, v in values.items()])
        for task, level, message, values in statuses])


def _text(value: Any) -> str:
    return f'{value:.6g}' if isinstance(value, float) else str(value)


OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def scheduling_status(node: Node) -> tuple[str, int, str, dict]:
    """The '<node>: scheduling' status: what the node's process got from the kernel (set by
    the runtime as ``node.scheduling``), WARN when a request was refused."""
    outcome = getattr(node, 'scheduling', None)
    if outcome is None:
        return (SCHEDULING_TASK, WARN, 'not applied', {})
    values = outcome.as_dict()
    return (SCHEDULING_TASK, WARN if outcome.refused else OK,
            outcome.describe()
            + (' (refused: ' + values['refused'] + ')' if outcome.refused else ''), values)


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


# real_time: diagnostics go out in a period's slack only when at least this many times what
# the last publish took is left before the next deadline's guard band (else at the next
# deadline, after its sample: a publish begun late would make the node wake late)
SLACK_FACTOR = 2


class SlackPublication:
    """When a real-time loop publishes its diagnostics: in a period's slack once they are
    due (``due``), or after the next deadline's sample when no slack came (``at_deadline``);
    ``publishing(publish)`` times what a publish takes (CLOCK_MONOTONIC)."""

    def __init__(self) -> None:
        self.due = False
        self._waited = False
        self._cost_ns = 0

    def fits(self, clock) -> bool:
        """Due, and the time left before ``clock``'s guard band (a DeadlineClock; None: no
        loop) holds a publish (SLACK_FACTOR times the last one)."""
        return self.due and (clock is None or clock.guard_ns() - time.monotonic_ns()
                             >= SLACK_FACTOR * self._cost_ns)

    def at_deadline(self) -> bool:
        """After a deadline's sample: whether to publish now (due since the period before
        and no slack came)."""
        if not self.due:
            return False
        if self._waited:
            return True
        self._waited = True
        return False

    def publishing(self, publish: Callable[[], None]) -> None:
        self.due = self._waited = False
        started = time.monotonic_ns()
        publish()
        self._cost_ns = time.monotonic_ns() - started


def with_response(text: str, response: str) -> str:
    """A status message and what the node does about it ('intruder: ...; not commanding')."""
    return f'{text}; {response}' if response else text
