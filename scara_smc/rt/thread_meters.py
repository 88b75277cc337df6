"""What the runaway watchdog measures of a process's real-time threads over a sliding
window: the CPU they used (RealTimeMeter) and whether a busy one ran the whole window without
blocking once (UnblockedThreads)."""
from __future__ import annotations

from collections import deque

from scara_smc.rt.process_threads import ProcessThreads, ThreadSample


class RealTimeMeter:
    """Real-time CPU time of a process over a sliding window, from successive samples."""

    def __init__(self, window_ns: int) -> None:
        self._window_ns = window_ns
        self._history: deque[tuple[int, dict[int, int]]] = deque()

    def add(self, now_ns: int, samples: list[ThreadSample]) -> tuple[float, dict[int, float]]:
        """Record ``samples`` taken at ``now_ns``; (real-time CPUs used over the window, the
        same per thread id) once a whole window is covered, else (0, {})."""
        self._history.append((now_ns, {s.tid: s.cpu_ns for s in samples if s.real_time}))
        while len(self._history) > 2 and now_ns - self._history[1][0] >= self._window_ns:
            self._history.popleft()
        start_ns, start = self._history[0]
        span = now_ns - start_ns
        if span < self._window_ns:
            return 0.0, {}
        per_thread = {}
        for sample in samples:
            if sample.real_time and sample.tid in start:
                per_thread[sample.tid] = (sample.cpu_ns - start[sample.tid]) / span
        return sum(per_thread.values()), per_thread


class UnblockedThreads:
    """Real-time threads that keep running without ever blocking.

    A thread whose share of a CPU between two looks is at least ``min_share`` is read for its
    voluntary context switches (it blocked: slept, waited); ``add`` returns a thread that
    stayed that busy for a whole window without one. A loop that fits its period blocks
    every period; one spinning in a library, or whose work no longer fits, never does. This
    holds whatever share of the CPU the thread gets (on a host where other real-time work
    takes most of each CPU the thread's share of wall time can stay far below a budget
    while it still never lets a normal process run).
    """

    def __init__(self, window_ns: int, min_share: float = 0.2) -> None:
        self._window_ns = window_ns
        self._min_share = min_share
        self._last: dict[int, tuple[int, int]] = {}  # tid -> (time, cpu ns) at the last look
        self._since: dict[int, tuple[int, int]] = {}  # tid -> (time, switches) busy since

    def add(self, now_ns: int, samples: list[ThreadSample], threads: ProcessThreads
            ) -> tuple[int, float] | None:
        """(tid, s it ran unblocked) of a thread busy and unblocked for a window, or None."""
        found = None
        for sample in samples:
            if not sample.real_time:
                continue
            previous = self._last.get(sample.tid)
            self._last[sample.tid] = (now_ns, sample.cpu_ns)
            if previous is None:
                continue
            share = (sample.cpu_ns - previous[1]) / max(now_ns - previous[0], 1)
            if share < self._min_share:
                self._since.pop(sample.tid, None)
                continue
            switches = threads.voluntary_switches(sample.tid)
            since = self._since.get(sample.tid)
            if switches is None:
                continue
            if since is None or since[1] != switches:
                self._since[sample.tid] = (now_ns, switches)
            elif now_ns - since[0] >= self._window_ns and found is None:
                found = (sample.tid, (now_ns - since[0]) * 1e-9)
        return found
