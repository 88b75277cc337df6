"""A watchdog against runaway real-time threads: no thread of a real-time process keeps a CPU.

ROS-free, standard library only. A SCHED_FIFO thread that spins (a Fast DDS writer looping on
a failed lock, a transport polling a dead peer's port, a loop whose work no longer fits its
period) is not a slow node but a frozen machine: nothing of normal priority runs on that CPU
any more, a shell included. The watchdog bounds that.

Why a separate process: a watchdog thread inside the node's Python process needs the GIL to
run, and a thread spinning inside a C library (rclpy's publish, Fast DDS) may hold it for
ever; it may also hold a lock the watchdog would need. A forked child shares neither: it
runs only system calls, on a CPU the runaway cannot deny it (priority 99, above every thread
it watches, and on no fixed CPU).

Every ``check_period_s`` the child reads the CPU time of each thread of the watched process
(``/proc/PID/task/TID/schedstat``: ns on CPU) and its policy (sched_getscheduler),
and sums the time the real-time threads (fifo, rr) used over the last ``window_s``:

    rt_share = sum over real-time threads of delta cpu_ns / window_ns        (CPUs)

When ``rt_share > share`` (e.g. 0.9 of one CPU over 0.2 s; over ``startup_window_s`` until the
process says its loop runs) it demotes every thread of the
process to SCHED_OTHER (so the machine is usable again at once, whatever the process does
next), writes one JSON line to the pipe the process reads (``RunawayWatchdog.tripped``), a
file in ``report_dir`` when one is given (the experiment tool watches it: a process wedged
inside a library cannot report anything itself) and a line on stderr. From then on, any
thread that becomes real-time again is demoted too. The child ends with the process (parent
death signal, and its parent id checked on every look).
"""
from __future__ import annotations

import ctypes
import json
import os
import select
import signal
import sys
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path

_RESET_ON_FORK = getattr(os, 'SCHED_RESET_ON_FORK', 0)
_REAL_TIME = {os.SCHED_FIFO, os.SCHED_RR}
_PR_SET_PDEATHSIG = 1
# environment variable naming the folder where a tripped watchdog leaves its report
REPORT_DIR_ENV = 'SCARA_SMC_RUNAWAY_DIR'


@dataclass(frozen=True)
class RunawayBudget:
    """How much CPU the real-time threads of one process may use, and how often to look.

    share: CPUs (summed over the process's real-time threads) over ``window_s``; a thread
    looping for ever uses 1.0, a healthy 1 kHz loop a fraction of it. check_period_s: time
    between looks (the reaction time is at most window_s + check_period_s).
    startup_window_s: the window until the process arms its watchdog (``arm()``, once its
    loop runs): start-up (imports, rclpy.init, building the nodes) is CPU-bound work that a
    real-time process does at 100 % for a while, legitimately; a hang there is caught too,
    later.
    """

    share: float = 0.9
    window_s: float = 0.2
    check_period_s: float = 0.02
    startup_window_s: float = 10.0

    def __post_init__(self) -> None:
        if not 0.0 < self.share:
            raise ValueError(f'share must be > 0 CPUs, not {self.share}')
        if not self.window_s <= self.startup_window_s:
            raise ValueError(f'startup_window_s ({self.startup_window_s}) must be at least '
                             f'window_s ({self.window_s})')
        if not 0.0 < self.check_period_s <= self.window_s:
            raise ValueError(f'check_period_s ({self.check_period_s}) must be > 0 and at most '
                             f'window_s ({self.window_s})')


@dataclass(frozen=True)
class ThreadSample:
    tid: int
    real_time: bool
    cpu_ns: int


class ProcessThreads:
    """The threads of one process, sampled cheaply: each thread's schedstat stays open and is
    re-read with pread, its policy is one system call (about 2 us a thread here, against
    60 us for opening and parsing its /proc files every time: the watchdog runs above the
    loop, so whatever it costs delays the loop)."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self._task = f'/proc/{pid}/task'
        self._open: dict[int, int] = {}  # tid -> descriptor of its schedstat

    def sample(self) -> list[ThreadSample]:
        """CPU time so far (ns) and policy of every thread (those that end meanwhile are left
        out); OSError once the process is gone."""
        tids = {int(t) for t in os.listdir(self._task)}
        for tid in set(self._open) - tids:
            os.close(self._open.pop(tid))
        samples = []
        for tid in tids:
            try:
                if tid not in self._open:
                    self._open[tid] = os.open(f'{self._task}/{tid}/schedstat', os.O_RDONLY)
                cpu_ns = int(os.pread(self._open[tid], 128, 0).split()[0])
                policy = os.sched_getscheduler(tid) & ~_RESET_ON_FORK
            except (OSError, ValueError, IndexError):
                continue
            samples.append(ThreadSample(tid, policy in _REAL_TIME, cpu_ns))
        return samples

    def name(self, tid: int) -> str:
        """'name[tid]' of a thread (its comm), or '[tid]' once it is gone."""
        try:
            with open(f'{self._task}/{tid}/comm') as comm:
                return f'{comm.read().strip()}[{tid}]'
        except OSError:
            return f'[{tid}]'

    def close(self) -> None:
        for descriptor in self._open.values():
            os.close(descriptor)
        self._open.clear()


def demote_real_time_threads(threads: ProcessThreads) -> list[str]:
    """Set every real-time thread of the process to SCHED_OTHER; 'name[tid]' of each."""
    demoted = []
    for thread in threads.sample():
        if thread.real_time:
            try:
                os.sched_setscheduler(thread.tid, os.SCHED_OTHER, os.sched_param(0))
                demoted.append(threads.name(thread.tid))
            except OSError:  # ended meanwhile
                pass
    return demoted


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


def _watch(pid: int, name: str, budget: RunawayBudget, control_fd: int, write_fd: int,
           report_dir: str) -> None:
    """The watchdog child's loop: until ``control_fd`` (the process's end of a pipe) closes."""
    meter = RealTimeMeter(round(budget.startup_window_s * 1e9))
    window_s = budget.startup_window_s
    threads = ProcessThreads(pid)
    tripped = False
    while os.getppid() == pid:
        ready, _, _ = select.select([control_fd], [], [], budget.check_period_s)
        if ready:
            data = os.read(control_fd, 64)
            if not data:  # the process closed its end: it is gone or done
                break
            if b'a' in data and window_s != budget.window_s:  # armed: the loop runs
                meter = RealTimeMeter(round(budget.window_s * 1e9))
                window_s = budget.window_s
        try:
            samples = threads.sample()
        except OSError:
            break
        if tripped:
            if any(t.real_time for t in samples):
                demote_real_time_threads(threads)
            continue
        share, per_thread = meter.add(time.monotonic_ns(), samples)
        if share <= budget.share:
            continue
        demoted = demote_real_time_threads(threads)
        busiest = sorted(per_thread.items(), key=lambda kv: -kv[1])[:4]
        report = {'process': name, 'pid': pid, 'rt_cpus': round(share, 3),
                  'budget_cpus': budget.share, 'window_s': window_s,
                  'threads': {threads.name(tid): round(v, 3) for tid, v in busiest},
                  'demoted': demoted,
                  'time': time.time()}
        line = json.dumps(report)
        try:
            os.write(write_fd, (line + '\n').encode())
        except OSError:
            pass
        if report_dir:
            try:
                (Path(report_dir) / f'runaway-{name}-{pid}.json').write_text(line + '\n')
            except OSError:
                pass
        os.write(2, (f'{name}: {describe(report)}\n').encode())
        tripped = True
    os._exit(0)


def describe(report: dict) -> str:
    """One line for a runaway report."""
    threads = ', '.join(f'{k} {v:.0%}' for k, v in report['threads'].items())
    return (f"runaway: real-time threads of process {report['pid']} used "
            f"{report['rt_cpus']:.2f} CPUs over {report['window_s']:g} s (budget "
            f"{report['budget_cpus']:g}; {threads}); every thread demoted to SCHED_OTHER")


class RunawayWatchdog:
    """The handle a process keeps of its watchdog child (see the module docstring).

    ``start`` forks the child; call it from the main thread before any library starts
    threads (before ``rclpy.init``). ``tripped()`` is cheap (a non-blocking read) and
    returns the child's report once it has fired, else None.
    """

    def __init__(self, pid: int, read_fd: int, control_fd: int, child: int,
                 budget: RunawayBudget) -> None:
        self.pid = pid
        self.budget = budget
        self._control_fd = control_fd
        self.child = child
        self._read_fd = read_fd
        self._buffer = b''
        self.report: dict | None = None

    @classmethod
    def start(cls, name: str, budget: RunawayBudget, priority: int | None = None,
              report_dir: str | None = None) -> RunawayWatchdog:
        """Fork the watchdog of this process at ``priority`` (default: the highest
        SCHED_FIFO priority); OSError if it cannot be started."""
        parent = os.getpid()
        read_fd, write_fd = os.pipe()
        control_read, control_write = os.pipe()
        os.set_blocking(read_fd, False)
        top = os.sched_get_priority_max(os.SCHED_FIFO) if priority is None else priority
        report_dir = os.environ.get(REPORT_DIR_ENV, '') if report_dir is None else report_dir
        child = os.fork()
        if child == 0:  # pragma: no cover (runs in the child; tested through its effects)
            try:
                os.close(read_fd)
                os.close(control_write)
                signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is for the parent
                signal.signal(signal.SIGTERM, signal.SIG_DFL)
                ctypes.CDLL(None).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
                os.sched_setaffinity(0, range(os.cpu_count() or 1))
                try:
                    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(top))
                except OSError:
                    pass  # no real-time rights: nothing real-time to watch either
                _watch(parent, name, budget, control_read, write_fd, report_dir)
            finally:
                os._exit(0)
        os.close(write_fd)
        os.close(control_read)
        return cls(parent, read_fd, control_write, child, budget)

    @property
    def budget_text(self) -> str:
        return f'{self.budget.share:g} CPUs over {self.budget.window_s:g} s'

    def tripped(self) -> dict | None:
        """The watchdog's report once it fired (the threads are SCHED_OTHER then)."""
        if self.report is None:
            try:
                self._buffer += os.read(self._read_fd, 65536)
            except BlockingIOError:
                return None
            except OSError:
                return None
            line, newline, _ = self._buffer.partition(b'\n')
            if newline:
                self.report = json.loads(line)
        return self.report

    def arm(self) -> None:
        """The loop runs: from now on the budget holds over ``window_s``."""
        try:
            os.write(self._control_fd, b'a')
        except OSError:
            pass

    def stop(self) -> None:
        """End the child (it also ends by itself with this process)."""
        for fd in (self._control_fd,):
            try:
                os.close(fd)
            except OSError:
                pass
        try:
            os.kill(self.child, signal.SIGKILL)
            os.waitpid(self.child, 0)
        except (ProcessLookupError, ChildProcessError):
            pass
        try:
            os.close(self._read_fd)
        except OSError:
            pass


def main(argv: list[str] | None = None) -> int:
    """Watch one running process from outside: ``python -m scara_smc.runaway PID
    [SHARE] [WINDOW_S]`` (for processes started without the built-in watchdog)."""
    args = sys.argv[1:] if argv is None else argv
    if not args or not args[0].isdigit():
        print('usage: python -m scara_smc.runaway PID [SHARE_CPUS] [WINDOW_S]', file=sys.stderr)
        return 2
    pid = int(args[0])
    budget = RunawayBudget(float(args[1]) if len(args) > 1 else 0.9,
                           float(args[2]) if len(args) > 2 else 0.2)
    meter = RealTimeMeter(round(budget.window_s * 1e9))
    threads = ProcessThreads(pid)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(99))
    except OSError:
        pass
    while True:
        try:
            share, _ = meter.add(time.monotonic_ns(), threads.sample())
        except OSError:  # the process is gone
            return 0
        if share > budget.share:
            print(f'runaway {share:.2f} CPUs: demoted {demote_real_time_threads(threads)}',
                  file=sys.stderr, flush=True)
        time.sleep(budget.check_period_s)


if __name__ == '__main__':
    raise SystemExit(main())
