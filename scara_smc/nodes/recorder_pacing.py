"""What the plant waits for from the run's recorder (required_subscriber): before the first
sample, until the recorder's readers count the plant's writers; in lock-step, whenever the
recorder reports on <recorder>/progress that it has fallen behind."""
from __future__ import annotations

import time
from typing import Any

from rclpy.subscription import Subscription
from std_msgs.msg import UInt64

from scara_smc.names import RECORDER_PROGRESS
from scara_smc.nodes.qos import PROGRESS_QOS, RECORDER_MAX_LAG


class RecorderPacing:
    """The recorder ``follow`` names, as ``node`` (the plant) waits for it. ``settle_s``:
    start_settle_time, given to a recorder that reports no progress (ros2 bag);
    ``on_progress()``: called with each report of the recorder's."""

    def __init__(self, node: Any, settle_s: float, on_progress) -> None:
        self._node = node
        self._settle = settle_s
        self._on_progress = on_progress
        self.progress: Subscription | None = None
        self.recorded: int | None = None  # the recorder's count of joint states (0: ready)
        self._unready_since: float | None = None  # writers matched, the recorder silent
        self.waiting_since: float | None = None  # lock-step: held for the recorder since

    def follow(self, recorder: str) -> None:
        """Wait for ``recorder`` ('' for none); its progress topic is its alone
        (InputGuard)."""
        node = self._node
        if self.progress is not None:
            node.guard.expected.pop(self.progress.topic_name, None)
            node.destroy_subscription(self.progress)
            self.progress = None
        self.recorded = self._unready_since = None
        if recorder:
            self.progress = node.create_subscription(
                UInt64, f'{recorder}/{RECORDER_PROGRESS}', self._on_report, PROGRESS_QOS)
            node.guard.expect(self.progress.topic_name, {recorder})

    def _on_report(self, msg: UInt64) -> None:
        self.recorded = msg.data
        self._on_progress()

    def unready(self) -> str:
        """What the first sample still waits for from the recorder, once the plant's writers
        have matched its readers ('' for nothing).

        A writer that counts a reader is not yet a reader that counts the writer: a
        volatile sample written in between never reaches it. So a recorder that reports
        its progress is waited for until it says (progress 0, RECORDER_READY_INTERVAL)
        that its readers of the plant's topics count their writers; a recorder that
        reports none (ros2 bag) is given start_settle_time from the writers' match.
        """
        if self.progress is None or self.recorded is not None:
            return ''
        if self.progress.get_publisher_count() > 0:
            return f'{self.progress.topic_name} (the recorder matched to every writer)'
        now = time.monotonic()
        if self._unready_since is None:
            self._unready_since = now
        return '' if now - self._unready_since >= self._settle else 'start_settle_time'

    def holds(self, published: int) -> bool:
        """lock_step, before the next sample: whether the recorder reports more than
        RECORDER_MAX_LAG of the ``published`` joint states missing (only a recorder that
        reports its progress is waited for); the wait is timed from the first hold."""
        behind = (self.recorded is not None and self.progress is not None
                  and self.progress.get_publisher_count() > 0
                  and published - self.recorded > RECORDER_MAX_LAG)
        if not behind:
            self.waiting_since = None
        elif self.waiting_since is None:
            self.waiting_since = time.monotonic()
        return behind

    def stall(self, published: int, timeout_s: float) -> str | None:
        """Why the run stops, once the recorder has held it for more than ``timeout_s``
        (lock_step_timeout); None while it may still catch up."""
        if self.waiting_since is None or time.monotonic() - self.waiting_since <= timeout_s:
            return None
        topic = self.progress.topic_name if self.progress else 'progress'
        return (f'the recorder {topic} reports {self.recorded} of {published} joint states '
                f'and has not caught up within lock_step_timeout = {timeout_s:g} s')
