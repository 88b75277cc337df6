"""A slower host on demand: each CPU loses a share of every short slice to a top-priority spinner.

    with SlowHost(4.0):      # everything else gets 1/4 of each CPU, in slices of 200 us
        ...

One child process per CPU, pinned there at SCHED_FIFO 99, spins for (1 - 1/factor) of every
``slice_us`` and sleeps the rest. Whatever else runs, real-time or not, gets 1/factor of the
CPU in pieces of at most ``slice_us``: CPU-bound work takes about ``factor`` times as long,
and a wake-up may wait up to one stolen slice, as on a host that is that much slower. The
children end with the block, with the process that started them (parent death signal) and by
themselves after ``max_s``. As a command: ``python bench/slow_host.py FACTOR CMD...``.
"""
from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import time

_PR_SET_PDEATHSIG = 1


def _steal(cpu: int, busy_ns: int, slice_ns: int, end_ns: int) -> None:
    ctypes.CDLL(None).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    os.sched_setaffinity(0, {cpu})
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(99))
    clock = time.monotonic_ns
    start = clock()
    while start < end_ns:
        stop = start + busy_ns
        while clock() < stop:
            pass
        start += slice_ns
        rest = start - clock()
        if rest > 0:
            time.sleep(rest * 1e-9)
        else:  # fell behind (the kernel's own work): start the next slice now
            start = clock()
    os._exit(0)


class SlowHost:
    """Context manager: the CPUs of this process look ``factor`` times slower inside it."""

    def __init__(self, factor: float, slice_us: float = 200.0, max_s: float = 3600.0) -> None:
        if not 1.0 <= factor <= 20.0:
            raise ValueError(f'factor must be between 1 and 20, not {factor}')
        self.factor = factor
        self._busy_ns = round(slice_us * 1e3 * (1.0 - 1.0 / factor))
        self._slice_ns = round(slice_us * 1e3)
        self._max_s = max_s
        self.pids: list[int] = []

    def __enter__(self) -> SlowHost:
        if self.factor == 1.0:
            return self
        end_ns = time.monotonic_ns() + round(self._max_s * 1e9)
        for cpu in sorted(os.sched_getaffinity(0)):
            pid = os.fork()
            if pid == 0:  # pragma: no cover (the child)
                try:
                    _steal(cpu, self._busy_ns, self._slice_ns, end_ns)
                finally:
                    os._exit(1)
            self.pids.append(pid)
        return self

    def __exit__(self, *exc) -> None:
        for pid in self.pids:
            try:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
            except (ProcessLookupError, ChildProcessError):
                pass
        self.pids.clear()


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    with SlowHost(float(argv[0])):
        try:
            return subprocess.call(argv[1:])
        except KeyboardInterrupt:
            return 130


if __name__ == '__main__':
    raise SystemExit(main(sys.argv[1:]))
