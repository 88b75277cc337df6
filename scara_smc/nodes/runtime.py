"""The process around scara_smc nodes: scheduling before rclpy.init, the spin loop with the
plant's deadline clock, the supervisor check and the flush at exit.

Order of a node process (``run_nodes``):
1. Resolve the first node's parameters from the command line as rcl will (package defaults,
   ``--params-file`` wildcards, ``-p``, then the node's own sections) and apply its
   ``scheduling.*`` request: memory lock, idle polling and CPUs for the process, the policy
   tried on this thread (a refusal is known before anything starts) and set back to normal,
   and fork the runaway watchdog (scara_smc.rt.runaway).
2. ``rclpy.init``, create the nodes (they declare and check their parameters) at normal
   priority, then apply the policy and priority (of the values as declared) to every thread
   of the process, Fast DDS's included (``scheduling.threads: loop``: this one only); the
   threads started later inherit it from their creator.
3. Spin one EventsExecutor. Nodes with a running ``deadline_clock`` (the real-time plant,
   the trajectory's batches) pace the loop, the nearest deadline first: the executor
   handles messages while the clock sleeps towards the next deadline, the clock alone is
   watched in the last ``spin_margin``, then the node's ``on_deadline`` runs. A period whose
   work left no time to sleep in (a host too slow for it) is followed by a turn of the
   executor all the same, so that services are answered and commands read.
"""
from __future__ import annotations

import dataclasses
import faulthandler
import gc
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable, Sequence

import rclpy
import rclpy.logging
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from scara_smc import entry
from scara_smc.names import STACKS_SIGNAL
from scara_smc.nodes.command_line import (
    command_line_values,
    command_line_warnings,
    namespaced_clock,
    usage,
    user_arguments,
)
from scara_smc.nodes.process_node import ProcessNode
from scara_smc.nodes.ros_env import (
    rcl_domain_id,
    remove_stale_shm_segments,
    use_discovery_profile,
)
from scara_smc.nodes.teardown import release_ros
from scara_smc.params.errors import ParameterError
from scara_smc.params.node_parameters import typed
from scara_smc.rt import process_requests, realtime
from scara_smc.rt.runaway import RunawayWatchdog
from scara_smc.rt.runaway import describe as describe_runaway

# Events handled after a period that left no time to wait in: more than arrive per period
# (one command answers each published sample; services and parameter events are rare), so
# that a backlog drains even on a host too slow for any slack.
_EVENTS_PER_FULL_PERIOD = 2
# Longest wait inside one spin_once, s: bounds how late a shutdown is noticed.
_SPIN_TIMEOUT = 0.1
# At exit, longest wait for subscribers to acknowledge the last messages, s (a reader that
# is gone without its participant's goodbye, SIGKILLed, would hold it for the whole lease):
# within the 5 s a Ctrl-C may take; shorter when the supervising process (and the recorder
# inside it) is gone.
_FLUSH_TIMEOUT = 3.0
_ORPHAN_FLUSH_TIMEOUT = 1.0
# Set by the experiment tool: nodes stop when that process is gone (even after a SIGKILL).
SUPERVISOR_ENV = 'SCARA_SMC_SUPERVISOR_PID'


# --- parameters before rclpy.init ------------------------------------------------------------


# --- scheduling ------------------------------------------------------------------------------

def refusal_message(outcome: realtime.SchedulingOutcome) -> str:
    """One line: what was refused, what the process runs with, and how to allow it."""
    return (f"scheduling refused ({'; '.join(outcome.refused)}; parameters "
            'scheduling.policy, scheduling.priority, scheduling.cpus, scheduling.lock_memory, '
            'scheduling.cpu_idle); '
            f'running with {outcome.policy} priority {outcome.priority}. To allow it: '
            f'{realtime.HOW_TO_ALLOW}; to make this an error: scheduling.required: true')


def apply_process_scheduling(kind: str, values: dict[str, Any], threads=None
                             ) -> tuple[realtime.SchedulingRequest, realtime.SchedulingOutcome]:
    """Apply the ``scheduling.*`` request of ``values`` (ParameterError if it is malformed)."""
    request = process_requests.scheduling_request(typed(kind, values), kind)
    return request, realtime.apply_scheduling(request, threads)


def schedule_worker_threads(kind: str, values: dict[str, Any], report_dir: str | None = None
                            ) -> realtime.SchedulingOutcome:
    """Apply ``scheduling.*`` of ``values`` to every thread of this process but the main one.

    For a recorder inside a tool that also starts processes: its DDS and spinning threads get
    the request, while the main thread, and so every child it starts, keeps normal
    scheduling. A refusal is reported in the outcome (ParameterError if malformed). Under a
    real-time request the process gets its runaway watchdog (its report goes to
    ``report_dir`` too, when given).
    """
    workers = [tid for tid in realtime.thread_ids() if tid != os.getpid()]
    request, outcome = apply_process_scheduling(kind, values, workers or [0])
    if request.real_time and not outcome.refused and not _worker_watchdogs:
        try:
            # a recorder with a backlog drains it without blocking, by design: judged by
            # its budget and by normal processes' starvation only
            budget = dataclasses.replace(
                process_requests.runaway_budget(typed(kind, values).scheduling),
                unblocked=False)
            watchdog = RunawayWatchdog.start(kind, budget, report_dir=report_dir)
            watchdog.arm()  # the threads it watches run already
            _worker_watchdogs.append(watchdog)
        except OSError as error:
            outcome.refused.append(f'runaway watchdog: {error}')
    return outcome


# the watchdog of schedule_worker_threads' threads, for the life of the process
_worker_watchdogs: list[RunawayWatchdog] = []


# --- the process -----------------------------------------------------------------------------

def _supervisor_pid() -> int | None:
    value = os.environ.get(SUPERVISOR_ENV, '')
    return int(value) if value.isdigit() else None


def _process_exists(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def run_nodes(factories: list[Callable[[], ProcessNode]], args: list[str] | None = None) -> int:
    """Schedule the process, create the nodes and spin them until shutdown; an exit code.

    A ParameterError (before or while constructing a node) and a refused scheduling request
    with ``scheduling.required`` print one line and return 2. A node may set ``exit_code``
    and call ``rclpy.try_shutdown(context=node.context)`` to stop the process with that code.
    The composed executable (several factories) takes the first node's scheduling.
    """
    # SIGINT and SIGTERM end the spin loop below (not inside rclpy), so that the publishers
    # can still deliver what subscribers have not acknowledged before the nodes go away;
    # from the first step on: a signal during start-up stops the node once it is built.
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):  # only a flag: never raise in a callback
        signal.signal(signum, lambda *_: stop.set())
    if entry.signal_received():  # taken before, its exception swallowed on the way
        stop.set()
    faulthandler.register(STACKS_SIGNAL, all_threads=True)
    faulthandler.enable(all_threads=True)  # a crash in a library writes its stacks to the log
    kind = getattr(factories[0], 'default_name', 'scara_smc')
    argv = list(sys.argv if args is None else args)
    program = Path(argv[0]).name if argv else kind
    extra = user_arguments(argv)
    if any(arg in ('-h', '--help') for arg in extra):
        print(usage(program, factories))
        return 0
    if extra:
        print(f"{program}: unknown argument(s) {' '.join(extra)} (ROS arguments go after "
              '--ros-args; --help for usage)', file=sys.stderr)
        return 2
    try:
        rcl_domain_id(os.environ.get('ROS_DOMAIN_ID', ''))  # one Fast DDS can open
    except ValueError as error:
        _log(kind).error(str(error))
        return 2
    try:
        values = command_line_values(kind, argv)
        allowed_cpus = realtime.available_cpus()  # before the loop's thread is pinned
        request = process_requests.scheduling_request(typed(kind, values), kind)
        # Applied now to this thread (what is refused is known before anything starts; the
        # memory lock and the CPUs hold for every later thread), then the policy steps down
        # until the nodes are built (below): start-up is CPU-bound work that would otherwise
        # hold a CPU against every normal process for a second or more.
        outcome = realtime.apply_scheduling(request, [0])
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (ParameterError, FileNotFoundError) as error:
        _log(kind).error(str(error))
        return 2
    if outcome.refused and request.required:
        _log(kind).error(refusal_message(outcome))
        return 2
    # forked while this process has no library threads (before rclpy.init)
    watchdog = start_watchdog(kind, values, request)
    # a segment a killed process left half-made would hang rclpy.init below for ever
    remove_stale_shm_segments()
    use_discovery_profile()  # the package's Fast DDS profile unless the user chose one
    rclpy.init(args=namespaced_clock(kind, argv), signal_handler_options=SignalHandlerOptions.NO)
    nodes: list[ProcessNode] = []
    try:
        for factory in factories:
            nodes.append(factory())
        for node in nodes:  # autostart: configure (and activate) as a manager would
            node.start_lifecycle()
        declared = nodes[0].parameter_values
        # every thread that exists now (the BLAS pool, rclpy's and Fast DDS's threads; those
        # started later inherit it from their creator) or, loop only, this one
        request = process_requests.scheduling_request(typed(kind, declared), kind)
        outcome = realtime.apply_scheduling(
            request, [0] if request.loop_thread_only else realtime.thread_ids())
        if request.cpus:  # the loop's thread stays on its CPU; the library's may use any
            realtime.widen_library_threads(allowed_cpus)
        if watchdog is None:
            watchdog = start_watchdog(kind, declared, request)
        if outcome.refused and request.required:
            raise ParameterError(refusal_message(outcome))
    except ParameterError as error:
        name = getattr(factory, 'default_name', 'scara_smc')
        _log(name).error(str(error))
        release_ros(nodes)
        if watchdog is not None:
            watchdog.stop()
        return 2
    for node, factory in zip(nodes, factories):
        node.scheduling = outcome
        for warning in command_line_warnings(getattr(factory, 'default_name', kind), argv):
            node.get_logger().warning(warning)
    if outcome.caution():
        nodes[0].get_logger().warning(outcome.caution())
    if outcome.refused:
        nodes[0].get_logger().warning(refusal_message(outcome))
    else:
        nodes[0].get_logger().info(
            f"scheduling: {outcome.describe()}"
            + (f' ({"loop thread" if request.loop_thread_only else "every thread"}; '
               f'runaway watchdog: {watchdog.budget_text})' if watchdog else ''))
    try:
        return _spin(nodes, stop, watchdog)
    finally:
        if watchdog is not None:
            watchdog.stop()


def start_watchdog(kind: str, values: dict[str, Any], request: realtime.SchedulingRequest
                   ) -> RunawayWatchdog | None:
    """The process's runaway watchdog (scara_smc.rt.runaway) when ``request`` is real-time."""
    if not request.real_time:
        return None
    try:
        budget = process_requests.runaway_budget(typed(kind, values).scheduling)
        return RunawayWatchdog.start(kind, budget)
    except OSError as error:
        _log(kind).warning(f'the runaway watchdog did not start: {error}')
        return None


def _log(name: str):
    """The ROS logger of a node that is not built (yet): a refusal before rclpy.init or
    during the nodes' construction goes where the node's own log lines go."""
    return rclpy.logging.get_logger(name)


def _report_runaway(nodes: list[ProcessNode], report: dict) -> None:
    """The watchdog fired: every node hears it (the plant goes to safe torque off)."""
    text = describe_runaway(report)
    for node in nodes:
        node.on_runaway(text)
    nodes[0].get_logger().error(text)


def _spin(nodes: list[ProcessNode], stop: threading.Event,
          watchdog: RunawayWatchdog | None = None) -> int:
    executor = EventsExecutor()
    for node in nodes:
        executor.add_node(node)
    # Everything built so far lives as long as the process: keep it out of the cyclic
    # collector's generations, so that a collection during the loop scans only new objects.
    gc.collect()
    gc.freeze()
    supervisor = _supervisor_pid()
    flush_timeout = _FLUSH_TIMEOUT
    if watchdog is not None:
        watchdog.arm()  # the loop runs from here: the budget holds over its short window

    def sleep(seconds: float) -> None:
        executor.spin_once(timeout_sec=seconds)

    try:
        # EventsExecutor.spin() of rclpy 7.1 does not run timers and ignores SIGINT; its
        # spin_once() does both, so the loop is driven from here.
        checked = time.monotonic()
        running = True
        runaway = False
        while running and not stop.is_set():
            clocks = [(n.deadline_clock, n) for n in nodes if n.deadline_clock is not None]
            if not clocks:
                executor.spin_once(timeout_sec=_SPIN_TIMEOUT)
            else:
                clock, owner = min(clocks, key=lambda pair: pair[0].deadline_ns())
                slack = time.monotonic_ns() < clock.guard_ns()  # the wait will sleep in it
                now = clock.wait(sleep)
                if owner.deadline_clock is not None:  # not finished meanwhile
                    owner.on_deadline(now)
                if not slack:
                    # the work left no time before the next guard band (a slow host): the
                    # executor still gets its turn, so that commands are read and services
                    # and parameters answered however late the loop runs
                    for _ in range(_EVENTS_PER_FULL_PERIOD):
                        executor.spin_once(timeout_sec=0.0)
            if time.monotonic() - checked > _SPIN_TIMEOUT:  # not on every period
                checked = time.monotonic()
                running = (rclpy.ok(context=executor.context)
                           and not any(node.finalized for node in nodes))
                if watchdog is not None and not runaway and (report := watchdog.tripped()):
                    runaway = True
                    _report_runaway(nodes, report)
                if supervisor and not _process_exists(supervisor):
                    nodes[0].get_logger().warning(f'supervising process {supervisor} is gone; '
                                                  'stopping')
                    flush_timeout = _ORPHAN_FLUSH_TIMEOUT
                    break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        code = max((node.exit_code for node in nodes), default=0)
        if rclpy.ok():
            flush_publishers(nodes, flush_timeout)
        release_ros(nodes, executor)
    return code


def flush_publishers(nodes: Sequence[Node], timeout: float = _FLUSH_TIMEOUT) -> None:
    """Wait up to ``timeout`` s until every reliable subscriber acknowledged what was
    published."""
    deadline = time.monotonic() + timeout
    for node in nodes:
        for publisher in node.publishers:
            left = deadline - time.monotonic()
            if left <= 0:
                return
            try:
                publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
            except Exception:  # noqa: BLE001 (a publisher of a failed node: nothing to flush)
                pass
