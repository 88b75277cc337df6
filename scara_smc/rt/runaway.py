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
process says its loop runs), when a busy real-time thread ran a whole window without blocking
(UnblockedThreads), or when the watchdog's normal-priority canary has not run for
``starvation_s`` while the process used real-time CPU, it demotes every thread of the
process to SCHED_OTHER (so the machine is usable again at once, whatever the process does
next), writes one JSON line to the pipe the process reads (``RunawayWatchdog.tripped``), a
file in ``report_dir`` when one is given (the experiment tool watches it: a process wedged
inside a library cannot report anything itself) and a line on stderr. From then on, any
thread that becomes real-time again is demoted too. The child ends with the process (parent
death signal, and its parent id checked on every look).
"""
from __future__ import annotations

import ctypes
import gc
import json
import mmap
import os
import select
import signal
import struct
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from scara_smc.rt.process_threads import ProcessThreads, ThreadSample, demote_real_time_threads
from scara_smc.rt.thread_meters import RealTimeMeter, UnblockedThreads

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
    starvation_s: also trip when a normal-priority canary (a process of the watchdog's that
    sleeps 10 ms at a time) has not run for this long while the process's real-time
    threads used at least a sixth of ``share``: what matters is that normal processes get
    the CPU, and on a host too slow for the loop the real-time threads of several processes
    can take every CPU while none of them alone exceeds ``share``; 0: off.
    unblocked: also trip when a real-time thread busy for at least a fifth of a CPU runs a
    whole window without blocking once (see UnblockedThreads); off for threads that drain
    a backlog by design (the recorder's).
    """

    share: float = 0.9
    window_s: float = 0.2
    check_period_s: float = 0.02
    startup_window_s: float = 10.0
    starvation_s: float = 0.0
    unblocked: bool = True

    def __post_init__(self) -> None:
        if not 0.0 < self.share:
            raise ValueError(f'share must be > 0 CPUs, not {self.share}')
        if not self.window_s <= self.startup_window_s:
            raise ValueError(f'startup_window_s ({self.startup_window_s}) must be at least '
                             f'window_s ({self.window_s})')
        if not 0.0 < self.check_period_s <= self.window_s:
            raise ValueError(f'check_period_s ({self.check_period_s}) must be > 0 and at most '
                             f'window_s ({self.window_s})')


# the canary's sleep, s: how often a normal process that wants the CPU asks for it here
_CANARY_SLEEP_S = 0.01


def _start_canary() -> mmap.mmap:
    """Fork the canary (SCHED_OTHER, every CPU, ends within 10 ms of the watchdog); the
    shared page it writes its last wake-up (CLOCK_MONOTONIC, s) into."""
    page = mmap.mmap(-1, mmap.PAGESIZE)
    struct.pack_into('d', page, 0, time.monotonic())  # a canary not run yet waits from now
    watchdog = os.getpid()
    if os.fork() == 0:  # pragma: no cover (the canary)
        try:  # system calls only: this is a fork of a fork of a threaded process
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
            os.sched_setaffinity(0, range(os.cpu_count() or 1))
            while os.getppid() == watchdog:
                struct.pack_into('d', page, 0, time.monotonic())
                time.sleep(_CANARY_SLEEP_S)
        finally:
            os._exit(0)
    return page


class RunawayJudge:
    """The rules of the module docstring over successive looks at one process's threads.

    Until ``arm()`` the windows are ``startup_window_s`` long and the canary is not consulted;
    ``check`` returns the figures of a look that breaks a rule (a report without the
    process's name), else None.
    """

    def __init__(self, budget: RunawayBudget, threads: ProcessThreads,
                 canary: mmap.mmap | None = None, armed: bool = False) -> None:
        self._budget = budget
        self._threads = threads
        self._canary = canary
        self._window(budget.window_s if armed else budget.startup_window_s)

    def _window(self, window_s: float) -> None:
        self.window_s = window_s
        self._meter = RealTimeMeter(round(window_s * 1e9))
        self._unblocked = UnblockedThreads(round(window_s * 1e9))

    @property
    def armed(self) -> bool:
        return self.window_s == self._budget.window_s

    def arm(self) -> None:
        if not self.armed:
            self._window(self._budget.window_s)

    def check(self, samples: list[ThreadSample], now_ns: int) -> dict | None:
        budget = self._budget
        share, per_thread = self._meter.add(now_ns, samples)
        spinning = (self._unblocked.add(now_ns, samples, self._threads) if budget.unblocked
                    else None)
        starved = 0.0
        if self._canary is not None and self.armed:
            last_canary = struct.unpack_from('d', self._canary, 0)[0]
            if last_canary > 0:  # (0: a page never written, no canary to go by)
                starved = time.monotonic() - last_canary - _CANARY_SLEEP_S
        causes = [cause for cause, tripped in (
            ('cpu_share', share > budget.share),
            ('unblocked', spinning is not None),
            ('starved', starved > budget.starvation_s and share > budget.share / 6)) if tripped]
        if not causes:
            return None
        busiest = sorted(per_thread.items(), key=lambda kv: -kv[1])[:4]
        name = self._threads.name
        return {'causes': causes, 'rt_cpus': round(share, 3), 'budget_cpus': budget.share,
                'window_s': self.window_s,
                'threads': {name(tid): round(v, 3) for tid, v in busiest},
                'normal_starved_s': round(starved, 3),
                'unblocked': {name(spinning[0]): round(spinning[1], 3)} if spinning else {},
                'starvation_s': budget.starvation_s}


def _watch(pid: int, name: str, budget: RunawayBudget, control_fd: int, write_fd: int,
           report_dir: str, canary: mmap.mmap | None) -> None:
    """The watchdog child's loop: until ``control_fd`` (the process's end of a pipe) closes."""
    threads = ProcessThreads(pid)
    judge = RunawayJudge(budget, threads, canary)
    tripped = False
    while os.getppid() == pid:
        ready, _, _ = select.select([control_fd], [], [], budget.check_period_s)
        if ready:
            data = os.read(control_fd, 64)
            if not data:  # the process closed its end: it is gone or done
                break
            if b'a' in data:  # armed: the loop runs
                judge.arm()
        try:  # once tripped, every look lists the threads: any that turns real-time again
            samples = threads.sample(refresh=tripped)
        except OSError:
            break
        if tripped:
            if any(t.real_time for t in samples):
                demote_real_time_threads(threads)
            continue
        figures = judge.check(samples, time.monotonic_ns())
        if figures is None:
            continue
        report = {'process': name, 'pid': pid, **figures,
                  'demoted': demote_real_time_threads(threads), 'time': time.time()}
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
    starved = report.get('normal_starved_s', 0.0)
    unblocked = report.get('unblocked') or {}
    why = ''.join(f'; {name} ran {s:.3f} s without blocking' for name, s in unblocked.items())
    if 'starved' in report.get('causes', ()):
        why += (f"; normal processes had not run for {starved:.3f} s (limit "
                f"{report.get('starvation_s', 0):g} s)")
    return (f"runaway: real-time threads of process {report['pid']} used "
            f"{report['rt_cpus']:.2f} CPUs over {report['window_s']:g} s (budget "
            f"{report['budget_cpus']:g}; {threads}){why}; every thread demoted to SCHED_OTHER")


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
                # the process's objects, inherited: never scanned here (a full collection
                # over them, copying each page it touches, would hold a CPU for ms at FIFO 99)
                gc.freeze()
                os.sched_setaffinity(0, range(os.cpu_count() or 1))
                canary = _start_canary() if budget.starvation_s > 0 else None
                _watch(parent, name, budget, control_read, write_fd, report_dir, canary)
            finally:
                os._exit(0)
        try:  # set from here: the child starts with this thread's priority and may never get
            os.sched_setscheduler(child, os.SCHED_FIFO, os.sched_param(top))  # to run itself
        except OSError:  # behind threads of that priority that spin already
            pass  # no real-time rights: nothing real-time to watch either
        os.close(write_fd)
        os.close(control_read)
        return cls(parent, read_fd, control_write, child, budget)

    @property
    def budget_text(self) -> str:
        return (f'{self.budget.share:g} CPUs over {self.budget.window_s:g} s'
                + (f', normal processes starved < {self.budget.starvation_s:g} s'
                   if self.budget.starvation_s else ''))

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
        try:
            os.close(self._control_fd)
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
    """Watch one running process from outside: ``python -m scara_smc.rt.runaway PID
    [SHARE] [WINDOW_S]`` (for processes started without the built-in watchdog)."""
    args = sys.argv[1:] if argv is None else argv
    if not args or not args[0].isdigit():
        print('usage: python -m scara_smc.rt.runaway PID [SHARE_CPUS] [WINDOW_S]', file=sys.stderr)
        return 2
    pid = int(args[0])
    window = float(args[2]) if len(args) > 2 else 0.2
    # the budget rule only: a process watched from outside has no canary, and its loop
    # threads are not known to block every period
    budget = RunawayBudget(float(args[1]) if len(args) > 1 else 0.9, window,
                           unblocked=False)
    threads = ProcessThreads(pid)
    judge = RunawayJudge(budget, threads, armed=True)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(99))
    except OSError:
        pass
    while True:
        try:
            figures = judge.check(threads.sample(), time.monotonic_ns())
        except OSError:  # the process is gone
            return 0
        if figures is not None:
            print(f"runaway {figures['rt_cpus']:.2f} CPUs: demoted "
                  f'{demote_real_time_threads(threads)}', file=sys.stderr, flush=True)
        time.sleep(budget.check_period_s)


if __name__ == '__main__':
    raise SystemExit(main())
