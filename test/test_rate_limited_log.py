"""RateLimitedLog: loop events reach the log at most once per interval, none uncounted."""
import time

from scara_smc.nodes.diagnostics import RateLimitedLog


class Lines:
    """Collects what a logger would print, per severity."""

    def __init__(self):
        self.lines = []

    def info(self, text):
        self.lines.append(('info', text))

    def warning(self, text):
        self.lines.append(('warning', text))

    def error(self, text):
        self.lines.append(('error', text))


def test_repeats_are_held_back_and_counted_in_the_next_message():
    lines = Lines()
    log = RateLimitedLog(lines, interval=0.2)
    for _ in range(5):
        log('warning', 'torque_off', 'safe torque off')
    log('info', 'torque_on', 'torque on')  # another event has its own interval
    assert lines.lines == [('warning', 'safe torque off'), ('info', 'torque on')]
    time.sleep(0.25)
    log('warning', 'torque_off', 'safe torque off')
    assert lines.lines[-1] == ('warning', 'safe torque off (4 more since the last such message)')
    log('error', 'abort', 'gave up')
    assert lines.lines[-1] == ('error', 'gave up')


def test_the_last_message_of_a_burst_is_logged_by_flush_once_its_interval_passed():
    lines = Lines()
    log = RateLimitedLog(lines, interval=0.2)
    log('warning', 'stale', 'input stale 1')
    log('info', 'fresh', 'fresh 1')
    log('warning', 'stale', 'input stale 2')  # held: within the interval
    log('warning', 'stale', 'input stale 3')
    log.flush()  # too early: nothing yet
    assert lines.lines == [('warning', 'input stale 1'), ('info', 'fresh 1')]
    time.sleep(0.25)
    log.flush()
    assert lines.lines[-1] == ('warning', 'input stale 3 (1 more since the last such message)')
    log.flush()
    assert len(lines.lines) == 3  # flushed once
