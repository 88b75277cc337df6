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
from scara_smc.names import CLOCK, STACKS_SIGNAL
from scara_smc.nodes.process_node import ProcessNode
from scara_smc.nodes.ros_env import (
    rcl_domain_id,
    remove_stale_shm_segments,
    use_discovery_profile,
)
from scara_smc.params import definitions, parameter_files, parameters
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
# At exit, longest wait for subscribers to acknowledge the last messages, s; shorter when
# the supervising process (and the recorder inside it) is gone.
_FLUSH_TIMEOUT = 10.0
_ORPHAN_FLUSH_TIMEOUT = 1.0
# Set by the experiment tool: nodes stop when that process is gone (even after a SIGKILL).
SUPERVISOR_ENV = 'SCARA_SMC_SUPERVISOR_PID'

# rcl command-line flags that take a value (``--ros-args`` section)
_FLAGS_WITH_VALUE = {'-p', '--param', '-r', '--remap', '--params-file', '-e', '--enclave',
                     '--log-level', '--log-file-name', '--log-config-file'}


# --- parameters before rclpy.init ------------------------------------------------------------

def _ros_arguments(argv: list[str]) -> list[str]:
    """The arguments inside ``--ros-args ... [--]`` sections."""
    inside, found = False, []
    for arg in argv:
        if arg == '--ros-args':
            inside = True
        elif arg == '--' and inside:
            inside = False
        elif inside:
            found.append(arg)
    return found


def _user_arguments(argv: list[str]) -> list[str]:
    """The arguments outside ``--ros-args ... [--]`` sections (without the program's name)."""
    inside, found = False, []
    for arg in argv[1:]:
        if arg == '--ros-args':
            inside = True
        elif arg == '--' and inside:
            inside = False
        elif not inside:
            found.append(arg)
    return found


def usage(program: str, factories: Sequence[Callable[[], ProcessNode]]) -> str:
    """What ``--help`` prints: how to start ``program``, and each node's topics and services
    (its module's docstring)."""
    docs = []
    for factory in factories:
        module = sys.modules.get(getattr(factory, '__module__', ''))
        doc = (module.__doc__ or '').strip() if module else ''
        if doc and doc not in docs:
            docs.append(doc)
    return '\n'.join([
        f'usage: ros2 run scara_smc {program} [--ros-args [--params-file FILE] '
        '[-p NAME:=VALUE] [-r FROM:=TO] ...]',
        '',
        *('\n'.join(docs).splitlines()),
        '',
        'Parameters: config/parameter_definitions.yaml (ros2 param list, ros2 param describe).',
        'Lifecycle: the node starts unconfigured; with autostart (the default) it configures '
        'and activates itself as a lifecycle manager would; with autostart false, ros2 '
        'lifecycle set NODE configure | activate | deactivate | cleanup | shutdown drives it.',
        'Exit codes: 0 done (or stopped by SIGINT/SIGTERM or shutdown), 1 the run failed, 2 '
        'bad parameters or arguments, 130/143 a signal before the node was built.'])


def _remaps(args: list[str]) -> list[tuple[str, str]]:
    """The ``-r FROM:=TO`` rules of ROS arguments, as (FROM, TO)."""
    return [(target, replacement) for flag, value in zip(args, args[1:] + [''])
            if flag in ('-r', '--remap')
            for target, _, replacement in [value.rpartition(':=')]]


def _node_name_remaps(args: list[str], kind: str) -> tuple[str, str]:
    """The node's name and namespace (without slashes) after ``__node`` and ``__ns`` remaps
    (for every node, or prefixed with ``kind:``)."""
    name, namespace = kind, ''
    for target, replacement in _remaps(args):
        node_prefix, _, what = target.rpartition(':')
        if node_prefix in ('', kind) and what == '__node':
            name = replacement
        elif node_prefix in ('', kind) and what == '__ns':
            namespace = replacement.strip('/')
    return name, namespace


def _resolve_command_line(kind: str, argv: list[str]
                          ) -> tuple[dict[str, Any], dict[str, tuple[Any, Any, str]], list[str]]:
    """Values of ``kind`` as rclpy resolves ``argv``; the ``-p`` values that another entry
    overrides: name -> (the -p value, the value used, where it comes from); and warnings.

    The values come in rcl's order (parameters.ParameterEntries, as for the tools): a ``-p``
    after a file whose node section came first wins, and one before it loses (rclcpp ranks
    node sections above ``/**`` instead, ros2/rclcpp#953).

    A name the node does not know, in ``-p`` or in a section naming the node, is a
    ParameterError; under ``/**`` (which a file shared with other packages' nodes may
    use) a name that no node of this package knows is a warning, and so is a section whose
    name is a near miss of this node's."""
    args = _ros_arguments(argv)
    name, namespace = _node_name_remaps(args, kind)
    full_name = '/' + f'{namespace}/{name}'.strip('/')
    values = definitions.default_values(kind)
    declared = definitions.definitions_for(kind)
    known = set(declared) | set(parameters.ROS_PARAMETERS)

    def own_name(key: str) -> bool:
        return key in known or key.startswith(parameters.ROS_PARAMETER_PREFIXES)
    entries = parameters.ParameterEntries()
    cli, warnings = {}, []
    for flag, value in zip(args, args[1:] + ['']):
        if flag in ('-p', '--param'):
            key, sep, raw = value.partition(':=')
            if not sep:
                raise ParameterError(f"-p {value}: expected name:=value")
            if not own_name(key):
                raise ParameterError(parameters.unknown_name(key, f' (-p) for {kind}', kind))
            cli[key] = parameter_files.load_yaml(raw, f'-p {value}')
            entries.add('/**', {key: cli[key]}, '-p')
        elif flag == '--params-file':
            for section, body in entries.add_file(value).items():
                applies = parameters.section_names_node(section, full_name)
                if applies and section.rsplit('/', 1)[-1] in ('*', '**'):  # shared
                    warnings += [parameters.unknown_name(key, f" under '{section}' in {value}")
                                 + ': no node of scara_smc uses it'
                                 for key in body if not parameters.is_known(key)]
                elif applies:
                    for key in body:
                        if not own_name(key):
                            raise ParameterError(parameters.unknown_name(
                                key, f" in section '{section}' of {value}", kind))
                elif ((tail := section.rsplit('/', 1)[-1]) != name
                      and tail not in parameters.SECTION_NODES
                      and parameters.closest(tail, [name])):
                    warnings.append(f"section '{section}' of {value} does not name this node "
                                    f"('{full_name}'): is it a typo?")
    winner = entries.apply(full_name, values)  # name: (section, where) of the value used
    if 'use_sim_time' in values and 'time_mode' in values:
        warnings += _time_mode_conflict(values['time_mode'], values['use_sim_time'])
    result = {key: values[key] for key in declared if key in values}
    parameters.check_values(kind, result)
    shadowed = {key: (cli[key], values[key], f"section '{winner[key][0]}' of {winner[key][1]}")
                for key in cli if key in declared and winner[key][1] != '-p'
                and values[key] != cli[key]}
    return result, shadowed, warnings


def _time_mode_conflict(time_mode: str, use_sim_time: Any) -> list[str]:
    """The warning for a ``use_sim_time`` that time_mode overrides (ros_parameters.
    apply_time_mode sets it from time_mode), or none."""
    sim_time = time_mode == 'lock_step'
    if use_sim_time == sim_time:
        return []
    source = "the plant's /clock" if sim_time else 'the wall clock'
    return [f'use_sim_time:={str(use_sim_time).lower()} is not applied: time_mode {time_mode} '
            f'runs on {source} (use_sim_time {str(sim_time).lower()})']


def namespaced_clock(kind: str, argv: list[str]) -> list[str]:
    """``argv`` with ``-r /clock:=/NS/clock`` when ``-r __ns:=/NS`` puts the process's nodes
    in a namespace (and /clock is not remapped already): the plant's lock-step clock and
    every node's time source stay inside their graph, so that several arms, each in a
    namespace of its own, share a domain without driving each other's time."""
    args = _ros_arguments(argv)
    _, namespace = _node_name_remaps(args, kind)
    clock_remapped = any(target.rpartition(':')[2] in (CLOCK, CLOCK.lstrip('/'))
                         for target, _ in _remaps(args))
    if not namespace or clock_remapped:
        return list(argv)
    return [*argv, '--ros-args', '-r', f'{CLOCK}:=/{namespace}{CLOCK}']


def command_line_values(kind: str, argv: list[str]) -> dict[str, Any]:
    """Parameters of the node ``kind`` as rcl resolves them from ``argv``, checked.

    Package defaults (``/**`` and the ``kind`` section), then the entries of --params-file
    sections and ``-p`` values (``/**``) that name the node (``plant``, ``/plant``,
    ``/ns/plant``, ``/**/plant``; a ``__node`` or ``__ns`` remap renames it), in the order
    rclpy applies them (_resolve_command_line).
    """
    return _resolve_command_line(kind, argv)[0]


def command_line_warnings(kind: str, argv: list[str]) -> list[str]:
    """One line per ``-p`` value that another entry overrides (see _resolve_command_line),
    per unknown name under ``/**`` and per section that looks meant for this node."""
    try:
        _, shadowed, warnings = _resolve_command_line(kind, argv)
    except (ParameterError, FileNotFoundError):
        return []  # reported where the values are resolved
    return [f'-p {key}:={cli} is shadowed by {where}, which sets {used}: rclpy applies '
            'parameter sections in the order their names first appear on the command line '
            "(-p counts as '/**'); give -p after the file that first names this node's "
            'section, or change the value there' for key, (cli, used, where) in shadowed.items()
            ] + warnings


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
    extra = _user_arguments(argv)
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
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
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
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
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
