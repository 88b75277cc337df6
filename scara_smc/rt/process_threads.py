"""The threads of a process as the runaway watchdog sees them: each one's CPU time and
whether it runs under a real-time policy, sampled cheaply (open schedstat files re-read), and
their demotion to normal scheduling."""
from __future__ import annotations

import os
from dataclasses import dataclass

_RESET_ON_FORK = getattr(os, 'SCHED_RESET_ON_FORK', 0)
_REAL_TIME = {os.SCHED_FIFO, os.SCHED_RR}


@dataclass(frozen=True)
class ThreadSample:
    tid: int
    real_time: bool
    cpu_ns: int


class ProcessThreads:
    """The threads of one process, sampled cheaply: the watchdog runs above the loop, so
    whatever a look costs delays the loop. Each thread's schedstat stays open and is re-read
    with pread (about 2 us a thread here, against 60 us for opening and parsing its /proc
    files every time); the list of threads and their policies (a directory listing and one
    system call a thread) are looked up again every ``refresh_every`` samples, and whenever
    ``sample(refresh=True)`` asks for it."""

    def __init__(self, pid: int, refresh_every: int = 5) -> None:
        self.pid = pid
        self._task = f'/proc/{pid}/task'
        self._open: dict[int, int] = {}  # tid -> descriptor of its schedstat
        self._status: dict[int, int] = {}  # tid -> descriptor of its status (busy threads)
        self._real_time: dict[int, bool] = {}  # tid -> its policy is fifo or rr
        self._refresh_every = refresh_every
        self._since_refresh = refresh_every  # the first sample looks everything up

    def sample(self, refresh: bool = False) -> list[ThreadSample]:
        """CPU time so far (ns) and policy of every thread (those that end meanwhile are left
        out); OSError at the first refresh after the process is gone."""
        self._since_refresh += 1
        if refresh or self._since_refresh >= self._refresh_every:
            self._refresh()
        samples = []
        for tid, descriptor in list(self._open.items()):
            try:
                cpu_ns = int(os.pread(descriptor, 64, 0).split(None, 1)[0])
            except (OSError, ValueError, IndexError):  # ended: dropped at the next refresh
                continue
            samples.append(ThreadSample(tid, self._real_time[tid], cpu_ns))
        return samples

    def _refresh(self) -> None:
        self._since_refresh = 0
        tids = {int(t) for t in os.listdir(self._task)}
        for tid in set(self._open) - tids:
            os.close(self._open.pop(tid))
            self._real_time.pop(tid, None)
        for tid in set(self._status) - tids:
            os.close(self._status.pop(tid))
        for tid in tids:
            try:
                if tid not in self._open:
                    self._open[tid] = os.open(f'{self._task}/{tid}/schedstat', os.O_RDONLY)
                policy = os.sched_getscheduler(tid) & ~_RESET_ON_FORK
            except OSError:  # ended meanwhile
                if tid in self._open:
                    os.close(self._open.pop(tid))
                self._real_time.pop(tid, None)
                continue
            self._real_time[tid] = policy in _REAL_TIME

    def name(self, tid: int) -> str:
        """'name[tid]' of a thread (its comm), or '[tid]' once it is gone."""
        try:
            with open(f'{self._task}/{tid}/comm') as comm:
                return f'{comm.read().strip()}[{tid}]'
        except OSError:
            return f'[{tid}]'

    def voluntary_switches(self, tid: int) -> int | None:
        """How often the thread has blocked so far (voluntary_ctxt_switches), None if gone."""
        try:
            if tid not in self._status:
                self._status[tid] = os.open(f'{self._task}/{tid}/status', os.O_RDONLY)
            text = os.pread(self._status[tid], 4096, 0)
        except OSError:
            return None
        start = text.find(b'voluntary_ctxt_switches:')
        return int(text[start:].split(None, 2)[1]) if start >= 0 else None

    def close(self) -> None:
        for descriptor in [*self._open.values(), *self._status.values()]:
            os.close(descriptor)
        self._open.clear()
        self._status.clear()
        self._real_time.clear()


def real_time_threads(pid: int) -> list[str]:
    """'name[tid]' of each real-time thread of ``pid`` now; OSError once it is gone."""
    threads = ProcessThreads(pid)
    try:
        return [threads.name(t.tid) for t in threads.sample() if t.real_time]
    finally:
        threads.close()


def demote_real_time_threads(threads: ProcessThreads) -> list[str]:
    """Set every real-time thread of the process to SCHED_OTHER; 'name[tid]' of each."""
    demoted = []
    for thread in threads.sample(refresh=True):
        if thread.real_time:
            try:
                os.sched_setscheduler(thread.tid, os.SCHED_OTHER, os.sched_param(0))
                demoted.append(threads.name(thread.tid))
            except OSError:  # ended meanwhile
                pass
    return demoted
