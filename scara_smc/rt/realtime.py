"""Real-time scheduling, memory locking, a deadline clock and bounded timing statistics.

ROS-free: the node runtime applies a :class:`SchedulingRequest` to its process before
``rclpy.init`` (so the DDS threads that Fast DDS creates later inherit it), and the plant
paces its periods on a :class:`DeadlineClock`. Everything here uses Linux system calls
through ``os`` and ``ctypes`` only.

Scheduling (sched(7)):
  other  SCHED_OTHER, the default time-sharing policy (nice 0); no priority.
  fifo   SCHED_FIFO, static priority 1-99: runs until it blocks or a higher priority wakes.
  rr     SCHED_RR, as fifo with a time slice among equal priorities.
A process may set fifo/rr when it has CAP_SYS_NICE (root) or an RLIMIT_RTPRIO at least the
priority (``/etc/security/limits.conf``: ``@realtime - rtprio 98``). mlockall(2) needs
CAP_IPC_LOCK or an RLIMIT_MEMLOCK above the process's size. Idle polling holds a CPU latency
QoS request of 0 us on /dev/cpu_dma_latency (as cyclictest does) for the life of the
process: idle CPUs poll instead of entering an idle state, whose exit delays every wake-up
(by tens of us on bare metal, more in a virtual machine, where halting exits to the host).
The device is root's (mode 0600) unless a udev rule opens it.
"""
from __future__ import annotations

import ctypes
import errno
import os
import struct
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

POLICIES = {'other': os.SCHED_OTHER, 'fifo': os.SCHED_FIFO, 'rr': os.SCHED_RR}
POLICY_NAMES = {number: name for name, number in POLICIES.items()}
REAL_TIME_POLICIES = ('fifo', 'rr')
# mlockall(2) flags, <sys/mman.h>
MCL_CURRENT, MCL_FUTURE = 1, 2
CPU_LATENCY_DEVICE = '/dev/cpu_dma_latency'
_held_latency_requests: list[int] = []  # open descriptors: the request lasts while open
_memory_locked: list[bool] = []  # [True] once this process's mlockall succeeded

HOW_TO_ALLOW = ('allow it with an rtprio limit (/etc/security/limits.conf: '
                "'<user> - rtprio 99' and 'memlock unlimited', then log in again), "
                "'setcap cap_sys_nice,cap_ipc_lock+ep' on the Python interpreter, or run as "
                'root')


def period_ns(period: float) -> int:
    """Sample period in integer nanoseconds (stamps are exact multiples of it)."""
    return round(period * 1e9)


class RequestError(ValueError):
    """A scheduling request that cannot be right on this machine; ``field`` names the part."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(message)
        self.field = field


@dataclass(frozen=True)
class SchedulingRequest:
    """What a process asks of the kernel.

    policy: 'other', 'fifo' or 'rr'; priority: 1-99 for fifo/rr (ignored for other);
    cpus: CPUs to run on (empty: leave the affinity alone); lock_memory: mlockall
    (MCL_CURRENT | MCL_FUTURE), so that no page fault stalls a period; idle_poll: hold a 0 us
    CPU latency request while the process lives; cpu_time_limit_s: under fifo or rr, the CPU
    time a thread may use without blocking before the kernel stops the process
    (RLIMIT_RTTIME: SIGXCPU, then SIGKILL a second later; 0: no limit); loop_thread_only:
    the policy and priority go to the loop's thread alone, applied after the libraries have
    started their threads (which keep normal scheduling), not to the whole process;
    required: a refused request stops the process instead of a warning.
    """

    policy: str = 'other'
    priority: int = 0
    cpus: tuple[int, ...] = ()
    lock_memory: bool = False
    idle_poll: bool = False
    cpu_time_limit_s: float = 0.0
    loop_thread_only: bool = False
    required: bool = False

    @property
    def real_time(self) -> bool:
        return self.policy in REAL_TIME_POLICIES


# SCHED_FIFO priority of the kernel's per-CPU threads (migration/N, watchdogd)
KERNEL_THREAD_PRIORITY = 99


@dataclass
class SchedulingOutcome:
    """What a process got: its policy, priority, CPUs and memory lock as the kernel reports
    them, and the reasons of whatever was refused."""

    policy: str
    priority: int
    cpus: tuple[int, ...]
    memory_locked: bool
    idle_poll: bool = False
    refused: list[str] = field(default_factory=list)

    def caution(self) -> str:
        """Why this scheduling, though granted, puts the machine at risk ('' if it does
        not): a real-time priority as high as the kernel's own per-CPU threads."""
        if self.policy in REAL_TIME_POLICIES and self.priority >= KERNEL_THREAD_PRIORITY:
            return (f'{self.policy} priority {self.priority} is that of the kernel\'s own '
                    'per-CPU threads (migration, watchdog): a loop that does not block there '
                    'holds off the kernel itself (parameter scheduling.priority)')
        return ''

    def describe(self) -> str:
        """One line: 'fifo priority 80, CPUs 1, memory locked, idle CPUs poll'."""
        return (f'{self.policy} priority {self.priority}, CPUs {cpu_list_text(self.cpus)}, '
                f"memory {'locked' if self.memory_locked else 'not locked'}"
                + (', idle CPUs poll' if self.idle_poll else ''))

    @classmethod
    def from_text(cls, values: dict[str, str]) -> SchedulingOutcome:
        """The outcome from as_dict()'s entries as text (a node's status on /diagnostics)."""
        return cls(policy=values['policy'], priority=int(values['priority']),
                   cpus=parse_cpu_list(values['cpus']),
                   memory_locked=values['memory_locked'] == 'True',
                   idle_poll=values.get('idle_poll') == 'True',
                   refused=[r for r in values.get('refused', '').split('; ') if r])

    def as_dict(self) -> dict:
        return {'policy': self.policy, 'priority': self.priority,
                'cpus': cpu_list_text(self.cpus), 'memory_locked': self.memory_locked,
                'idle_poll': self.idle_poll, 'refused': '; '.join(self.refused)}


# the largest CPU number a list may name (the kernel's CONFIG_NR_CPUS is at most 8192):
# a range is checked against it before it is expanded
MAX_CPU = 8191


def parse_cpu_list(text: str) -> tuple[int, ...]:
    """CPUs in the Linux list format ('0', '0,1', '0-3,6'); '' for none. ValueError if bad
    (a CPU above MAX_CPU too, before anything is expanded)."""
    cpus: set[int] = set()
    for part in filter(None, (p.strip() for p in text.split(','))):
        low, sep, high = part.partition('-')
        if not (low.isascii() and low.isdigit()) or (
                sep and not (high.isascii() and high.isdigit())):
            raise ValueError(f"'{part[:40]}' is not a CPU number or range (e.g. 0 or 0-1)")
        if len(low) > 5 or len(high) > 5 or max(int(low), int(high or 0)) > MAX_CPU:
            raise ValueError(f"'{part[:40]}': CPU numbers go up to {MAX_CPU}")
        first, last = int(low), int(high) if sep else int(low)
        if last < first:
            raise ValueError(f"range '{part}' runs backwards")
        cpus.update(range(first, last + 1))
    return tuple(sorted(cpus))


def cpu_list_text(cpus) -> str:
    """Inverse of parse_cpu_list for display: (0, 1) -> '0,1'."""
    return ','.join(str(c) for c in sorted(cpus))


def available_cpus() -> tuple[int, ...]:
    """CPUs this process may run on."""
    return tuple(sorted(os.sched_getaffinity(0)))


def check_request(request: SchedulingRequest) -> None:
    """RequestError naming the field when a request cannot be right on this machine."""
    if request.policy not in POLICIES:
        raise RequestError('policy', f"{request.policy!r} is not one of {', '.join(POLICIES)}")
    if request.real_time:
        low = os.sched_get_priority_min(POLICIES[request.policy])
        high = os.sched_get_priority_max(POLICIES[request.policy])
        if not low <= request.priority <= high:
            raise RequestError('priority', f'{request.priority} is outside {low}..{high}')
    missing = sorted(set(request.cpus) - set(range(os.cpu_count() or 1)))
    if missing:
        raise RequestError('cpus', f'CPU {cpu_list_text(missing)} does not exist on this '
                                   f'machine (CPUs 0-{(os.cpu_count() or 1) - 1})')


def _libc():
    return ctypes.CDLL(None, use_errno=True)


def lock_memory() -> None:
    """mlockall(MCL_CURRENT | MCL_FUTURE), once per process (MCL_FUTURE locks every later
    mapping as it is made, so a second call would only walk the pages again: 80-110 ms of
    kernel time with the nodes built); OSError with the errno if refused."""
    if _memory_locked:
        return
    if _libc().mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
        code = ctypes.get_errno()
        raise OSError(code, os.strerror(code))
    _memory_locked.append(True)


def hold_idle_polling() -> None:
    """Request 0 us CPU wake-up latency until this process exits; OSError if refused."""
    if _held_latency_requests:
        return
    descriptor = os.open(CPU_LATENCY_DEVICE, os.O_WRONLY)
    os.write(descriptor, struct.pack('i', 0))
    _held_latency_requests.append(descriptor)


def memory_locked(pid: int = 0) -> bool:
    """True when every page of ``pid`` is locked (VmLck equals VmRSS, roughly: VmLck > 0)."""
    status = (Path('/proc') / (str(pid) if pid else 'self') / 'status').read_text()
    for line in status.splitlines():
        if line.startswith('VmLck:'):
            return int(line.split()[1]) > 0
    return False


def thread_ids() -> list[int]:
    """Kernel ids of every thread of this process."""
    return [int(t) for t in os.listdir('/proc/self/task')]


def widen_library_threads(cpus) -> None:
    """Let every thread of this process but the calling one (the loop's) run on ``cpus``.

    A process whose threads are all pinned to one CPU at one SCHED_FIFO priority can lock
    itself up: Fast DDS's asynchronous writer thread loops on a failed try_lock of a writer
    mutex, and when the thread holding it has blocked, it queues behind the spinner on that
    CPU for ever (under FIFO an equal priority never preempts). With every CPU allowed, the
    holder runs on another one and releases the lock (BENCHMARKS.md, real-time runs in a
    row). Threads that end meanwhile are skipped."""
    caller = threading.get_native_id()
    for tid in thread_ids():
        if tid != caller:
            try:
                os.sched_setaffinity(tid, cpus)
            except OSError:
                pass


def current_scheduling(pid: int = 0) -> SchedulingOutcome:
    """Policy, priority, CPUs and memory lock of ``pid`` (0: this thread) as the kernel has
    them."""
    policy = os.sched_getscheduler(pid) & ~getattr(os, 'SCHED_RESET_ON_FORK', 0)
    return SchedulingOutcome(policy=POLICY_NAMES.get(policy, str(policy)),
                             priority=os.sched_getparam(pid).sched_priority,
                             cpus=tuple(sorted(os.sched_getaffinity(pid))),
                             memory_locked=memory_locked(pid))


def limit_real_time_cpu(seconds: float) -> None:
    """RLIMIT_RTTIME for this process: a real-time thread that runs ``seconds`` without a
    blocking system call gets SIGXCPU (which ends a Python process), and SIGKILL one second
    later. Every loop here blocks each period, so only a runaway (a thread spinning inside a
    library) reaches it, and then it cannot starve the machine."""
    import resource
    soft = round(seconds * 1e6)
    resource.setrlimit(resource.RLIMIT_RTTIME, (soft, soft + 1_000_000))


def apply_scheduling(request: SchedulingRequest, threads: list[int] | None = None
                     ) -> SchedulingOutcome:
    """Apply ``request`` to ``threads`` (default: the calling thread, whose children inherit
    it) and to the process's memory; return what was got. Refusals do not raise: each is
    described in ``refused`` ('fifo priority 80: Operation not permitted')."""
    check_request(request)
    targets = threads if threads is not None else [0]
    refused = []
    # the memory first, at the threads' present policy: mlockall faults in every mapped page
    # (50-100 ms of kernel time for a node), which under the real-time policy would keep the
    # CPU from every normal process meanwhile
    if request.lock_memory:
        try:
            lock_memory()
        except OSError as error:
            reason = error.strerror
            if error.errno in (errno.ENOMEM, errno.EPERM):
                reason += ' (RLIMIT_MEMLOCK or CAP_IPC_LOCK)'
            refused.append(f'lock_memory: {reason}')
    priority = request.priority if request.real_time else 0
    try:
        for tid in targets:
            os.sched_setscheduler(tid, POLICIES[request.policy], os.sched_param(priority))
    except OSError as error:
        what = f'{request.policy} priority {priority}' if request.real_time else request.policy
        refused.append(f'{what}: {error.strerror}')
    if request.cpus:
        try:
            for tid in targets:
                os.sched_setaffinity(tid, request.cpus)
        except OSError as error:
            refused.append(f'cpus {cpu_list_text(request.cpus)}: {error.strerror}')
    if request.real_time and request.cpu_time_limit_s > 0:
        try:
            limit_real_time_cpu(request.cpu_time_limit_s)
        except (OSError, ValueError) as error:
            refused.append(f'cpu_time_limit (RLIMIT_RTTIME): {error}')
    if request.idle_poll:
        try:
            hold_idle_polling()
        except OSError as error:
            refused.append(f'idle_poll ({CPU_LATENCY_DEVICE}): {error.strerror}')
    outcome = current_scheduling(targets[0])
    outcome.idle_poll = bool(_held_latency_requests)
    outcome.refused = refused
    return outcome


# --- a deadline clock ----------------------------------------------------------------------

@dataclass
class DeadlineClock:
    """Periods on absolute deadlines of CLOCK_MONOTONIC: deadline k = origin + k T.

    Deadlines never drift: each is computed from the origin, not from the previous wake-up.
    ``wait(sleep)`` calls ``sleep(seconds)`` (which may handle events meanwhile and return
    early) until ``spin_margin`` before the deadline, then spins on the clock alone until the
    deadline: the kernel's timed sleep wakes tens to hundreds of us late, the spin does not.
    The busy part of a period is at most ``spin_margin``, so a real-time process can never
    take a whole core through it; events that arrive within the margin wait until after the
    deadline's work (the margin is a guard band in front of each deadline).

    Missed deadlines: when a wake-up comes after one or more further deadlines have passed,
    those periods are *missed*: ``advance()`` moves to the latest deadline that has passed
    (the caller does the work of that one period, covering the whole elapsed time) and
    counts the skipped ones. Nothing is run twice to catch up.
    """

    period_ns: int
    spin_margin_ns: int
    origin_ns: int = 0
    index: int = 0  # the deadline being waited for
    missed: int = 0  # deadlines skipped so far

    def start(self, now_ns: int | None = None, wait_for_origin: bool = False) -> None:
        """Make ``now_ns`` (default: now) deadline 0; the next wait is for deadline 1, or for
        deadline 0 itself with ``wait_for_origin`` (an origin set ahead of now)."""
        self.origin_ns = time.monotonic_ns() if now_ns is None else now_ns
        self.index = 0 if wait_for_origin else 1
        self.missed = 0

    def deadline_ns(self, index: int | None = None) -> int:
        return self.origin_ns + (self.index if index is None else index) * self.period_ns

    def advance(self, now_ns: int) -> tuple[int, int]:
        """At a wake-up at ``now_ns`` (at or after the current deadline): (index of the
        period to run now, deadlines skipped), and wait for the one after it next."""
        latest = (now_ns - self.origin_ns) // self.period_ns
        skipped = max(latest - self.index, 0)
        self.index += skipped
        self.missed += skipped
        due = self.index
        self.index += 1
        return due, skipped

    def guard_ns(self) -> int:
        """Start of the guard band before the current deadline, ns: ``wait`` sleeps only
        when called before it."""
        return self.deadline_ns() - self.spin_margin_ns

    def wait(self, sleep: Callable[[float], None]) -> int:
        """Block until the current deadline; return the wake-up time, ns (monotonic)."""
        deadline = self.deadline_ns()
        guard = self.guard_ns()
        now = time.monotonic_ns()
        while now < guard:
            sleep((guard - now) * 1e-9)
            now = time.monotonic_ns()
        while now < deadline:  # the guard band: the clock only, no system call
            now = time.monotonic_ns()
        return now


def catch_up_spent(done: int, own: int, started_ns: int, budget_ns: int | None,
                   clock_ns: Callable[[], int] = time.monotonic_ns) -> bool:
    """Whether a period that started at ``started_ns`` and has done ``done`` steps must
    leave the rest of a backlog to the next periods (catch_up_share): once ``budget_ns`` of
    it has passed, but never before its ``own`` steps and one of the backlog are done, so
    that a backlog always shrinks however slow the host. ``budget_ns`` None: no bound."""
    return budget_ns is not None and done > own and clock_ns() - started_ns >= budget_ns


# --- bounded statistics ----------------------------------------------------------------------


