"""``experiment``: run the paper's experiment as a node graph, record it, report it.

Starts plant, trajectory and controller as separate processes (through ``ros2 run`` when it
is available, else the installed executables) or composed in one process (--composed),
records every topic into a rosbag2 MCAP bag (``ros2 bag record`` when installed, else the
built-in recorder in this process), waits until the graph is connected, starts the plant,
shows progress, stops everything and writes figures, metrics.json and report.md.

Output: runs/<name>/ with parameters.yaml (every node's resolved values), bag/, logs/,
run.json (samples, wall time, real-time factor, exit codes, the plant's loop statistics),
fig4..fig8 PNGs, metrics.json and report.md.

Unless set already, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a free ROS_DOMAIN_ID are
used, for this process and every child; discovery settings you give (range, static peers,
domain) are kept and printed. --external NODE[,NODE]: those nodes run elsewhere;
experiment waits for them, compares the parameters that define the experiment with the
run's and sets the run control it needs, through their parameter services. --namespace
NS: the graph in /NS, so that runs in namespaces of their own share a domain. Exit codes:
0 done, 1 a node failed or the graph stalled, 2 bad parameters or arguments (an external
node with other values), 130 interrupted.
"""
from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from scara_smc import build, parameters
from scara_smc.names import (
    CONTROLLER_LOOP,
    LOOP_STATUSES,
    PARAMETERS_KEY,
    PLANT_LOOP,
    TRAJECTORY_SETPOINTS,
    scheduling_status_name,
)
from scara_smc.tools.cli import add_parameter_arguments, at_least
from scara_smc.tools.ros_env import (
    DomainInUse,
    lock_given_domain_id,
    remove_stale_shm_segments,
    use_discovery_profile,
    use_localhost_ros,
)

NODE_EXECUTABLES = ('plant', 'trajectory', 'controller')
RECORDER = 'recorder'  # its parameter section (scheduling of the recording threads)
SCHEDULING_KEY = 'scara_smc.scheduling'  # custom_data entry: what each process got
COMPOSED_EXECUTABLE = 'composed'
# Wall-clock limits, s: discovery of the whole graph, and the settle time after it.
CONNECT_TIMEOUT = 30.0
SETTLE_TIME = 0.3
STOP_TIMEOUT = 20.0  # > the nodes flush timeout (10 s)
ABORT_STOP_TIMEOUT = 2.0  # after a failure: what is still unsent no longer matters
# After the nodes stop, the recorder keeps taking messages until none came for DRAIN_QUIET s.
DRAIN_QUIET = 0.3
DRAIN_TIMEOUT = 10.0
OBSERVER_NAME = 'scara_smc_experiment'  # the node that records, in this process
PROGRESS_INTERVAL = 0.5
PROGRESS_RATE_AFTER = 0.5  # s of wall time before the real-time factor is shown
PROGRESS_LOG_SHARE = 0.25  # not on a terminal: a progress line every quarter of the run


class ExperimentError(RuntimeError):
    """The experiment could not run to completion; the text says why."""


class Interrupted(Exception):
    """SIGINT or SIGTERM."""


def _raise_interrupted(signum, frame):
    raise Interrupted(signal.Signals(signum).name)


# --- parameters ---------------------------------------------------------------------------

def resolve(files, overrides) -> dict[str, dict[str, Any]]:
    """Every node's values and the recorder's, checked (including the builders'
    cross-parameter checks)."""
    values = parameters.graph_values(files, overrides)
    values[RECORDER] = parameters.node_values(RECORDER, files, overrides)
    build.check_graph(values)
    return values


def as_run(values: dict[str, dict[str, Any]], namespace: str = '') -> dict[str, dict[str, Any]]:
    """The values the nodes of an experiment run with: the plant waits for ~/start and does
    nothing after the last sample, and every node waits for the experiment's recorder (in
    the run's ``namespace``, '/arm1', or at the root)."""
    run = {node: dict(node_values) for node, node_values in values.items()}
    run['plant'].update(autostart=False, after_run='idle')
    for node in NODE_EXECUTABLES:
        run[node]['required_subscriber'] = f'{namespace}/{OBSERVER_NAME}'
    return run


def write_parameter_file(values: dict[str, dict[str, Any]], path: Path,
                         namespace: str = '') -> Path:
    """A ROS parameter file with each node's complete values (``as_run``), each section
    named after the node's fully qualified name in ``namespace`` ('/arm1/plant'), as rcl
    matches them ('plant' is /plant only)."""
    body = {}
    for node, node_values in values.items():
        tree: dict[str, Any] = {}
        for name, value in node_values.items():
            parts = name.split('.')
            branch = tree
            for part in parts[:-1]:
                branch = branch.setdefault(part, {})
            branch[parts[-1]] = value
        body[f'{namespace}/{node}' if namespace else node] = {'ros__parameters': tree}
    path.write_text('# every value each node of this run used (written by experiment)\n'
                    + yaml.safe_dump(body, sort_keys=False))
    return path


# --- processes ----------------------------------------------------------------------------

def ros2_available() -> bool:
    """True when ros2cli is installed and knows this package (a sourced colcon install)."""
    if shutil.which('ros2') is None:
        return False
    probe = subprocess.run(['ros2', 'pkg', 'prefix', 'scara_smc'], capture_output=True,
                           timeout=60)
    return probe.returncode == 0


def ros2_bag_problem() -> str | None:
    """Why ``ros2 bag record -s mcap`` cannot record here (None when it can): ros2cli
    without rosbag2 (a ros-core install) has no ``bag`` verb, and rosbag2 without
    rosbag2_storage_mcap has no mcap storage."""
    try:
        probe = subprocess.run(['ros2', 'bag', 'record', '--help'], capture_output=True,
                               text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as error:
        return f'ros2 bag record --help failed: {error}'
    if probe.returncode != 0:
        if "invalid choice: 'bag'" in probe.stderr:  # argparse's words, after ros2cli's metavar
            return 'no ros2 bag verb (rosbag2 is not installed: ros-jazzy-rosbag2)'
        last = (probe.stderr.strip().splitlines() or ['no output'])[-1]
        return f"no ros2 bag verb ({last.removeprefix('ros2: error: ')})"
    if 'mcap' not in probe.stdout:
        return 'ros2 bag has no mcap storage plugin (install rosbag2_storage_mcap)'
    return None


def choose_recorder(choice: str, use_ros2: bool) -> tuple[bool, str]:
    """(use ros2 bag, what to say): ``auto`` takes ros2 bag when ros2 runs the nodes and
    ros2 bag can record MCAP, else the built-in recorder."""
    if choice == 'builtin' or (choice == 'auto' and not use_ros2):
        return False, 'built-in recorder'
    problem = ros2_bag_problem()
    if problem is None:
        return True, 'ros2 bag record -s mcap'
    if choice == 'ros2bag':
        raise ExperimentError(f'--recorder ros2bag: {problem}')
    return False, f'built-in recorder ({problem})'


def add_custom_data(bag: Path, custom: dict[str, str]) -> None:
    """Add entries to the custom_data of a closed bag's metadata.yaml (what the built-in
    recorder writes itself), so that ``report`` reads the run's parameters from a bag
    recorded by ``ros2 bag record`` too."""
    path = bag / 'metadata.yaml'
    metadata = yaml.safe_load(path.read_text())
    info = metadata['rosbag2_bagfile_information']
    info['custom_data'] = {**(info.get('custom_data') or {}), **custom}
    path.write_text(yaml.safe_dump(metadata, sort_keys=False))


def node_command(executable: str, use_ros2: bool) -> list[str]:
    """How to start one of this package's executables."""
    if use_ros2:
        return ['ros2', 'run', 'scara_smc', executable]
    from scara_smc.install import executable as installed
    try:
        return [str(installed(executable))]
    except FileNotFoundError as error:
        raise ExperimentError(str(error)) from None


class Child:
    """A child process in its own process group, its output in a log file."""

    def __init__(self, name: str, command: list[str], log: Path, env: dict[str, str]) -> None:
        self.name = name
        self.log = log
        self._stream = open(log, 'w')
        self.proc = subprocess.Popen(command, stdout=self._stream, stderr=subprocess.STDOUT,
                                     env=env, start_new_session=True)

    def check(self) -> None:
        """ExperimentError if the process has exited."""
        code = self.proc.poll()
        if code is not None:
            tail = self.log.read_text().strip().splitlines()[-5:]
            raise ExperimentError(f'{self.name} exited with code {code} (log: {self.log})'
                                  + ''.join(f'\n  | {line}' for line in tail))

    def interrupt(self) -> None:
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGINT)  # the whole group: ros2 run too
            except ProcessLookupError:
                pass

    def wait(self, timeout: float) -> int:
        try:
            code = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            code = self.proc.wait()
        self._stream.close()
        return code


def stop_children(children: list[Child], drain=None, timeout: float = STOP_TIMEOUT
                  ) -> dict[str, int]:
    """Stop the first child (the plant, which drives the loop), let ``drain`` take what the
    others still have to deliver, then stop the rest together; each gets ``timeout`` s to
    exit before SIGKILL."""
    codes = {}
    if not children:
        return codes
    first, rest = children[0], children[1:]
    first.interrupt()
    codes[first.name] = first.wait(timeout)
    if drain is not None:
        drain()
    for child in rest:
        child.interrupt()
    deadline = time.monotonic() + timeout
    for child in rest:
        codes[child.name] = child.wait(max(deadline - time.monotonic(), 0.0))
    return codes


# --- the run ------------------------------------------------------------------------------

class Progress:
    """The run's simulated time on a tqdm bar, with the real-time factor once it means
    something (not in the first instant, where a few samples would read as hundreds x)."""

    def __init__(self, total_samples: int, period: float, quiet: bool,
                 terminal: bool | None = None) -> None:
        from tqdm import tqdm
        self.period = period
        self.total_samples = total_samples
        # not a terminal (a log file, CI): whole lines at every PROGRESS_LOG_SHARE of the run
        # instead of a bar redrawn with carriage returns
        self.lines = not quiet and not (sys.stderr.isatty() if terminal is None else terminal)
        self.logged_step = -1  # the last step of PROGRESS_LOG_SHARE logged; 0 is t = 0
        self.bar = tqdm(total=round((total_samples - 1) * period, 9), unit='s',
                        disable=quiet or self.lines,
                        file=sys.stderr, mininterval=PROGRESS_INTERVAL, leave=True,
                        bar_format='  t = {n:7.3f} / {total:.3f} s |{bar:20}| '
                                   '{percentage:3.0f}%  {desc}')
        self.started = time.monotonic()
        self.show(0)

    def show(self, samples: int) -> None:
        """``samples`` of the run are out (more than the run has, from a second plant on
        the domain, show as the end: the run's own checks name that publisher)."""
        sim = max(min(samples, self.total_samples) - 1, 0) * self.period
        elapsed = time.monotonic() - self.started
        rate = (f'{sim / elapsed:5.2f}x real time' if elapsed >= PROGRESS_RATE_AFTER
                else '  -   real time')
        total = (self.total_samples - 1) * self.period
        share = sim / total if total > 0 else 1.0
        step = math.floor(share / PROGRESS_LOG_SHARE + 1e-9)
        if self.lines and step > self.logged_step:
            self.logged_step = step
            print(f'experiment: t = {sim:.3f} / {total:.3f} s ({share:.0%}), {rate.strip()}',
                  file=sys.stderr, flush=True)
        self.bar.set_description_str(rate, refresh=False)
        self.bar.update(sim - self.bar.n)

    def close(self) -> None:
        self.bar.close()


@dataclass(frozen=True)
class RunPlan:
    """What a run is, decided before anything starts."""

    values: dict[str, dict[str, Any]]
    run_dir: Path
    samples: int
    streams: list
    lock_step: bool
    use_ros2: bool
    use_ros2_bag: bool
    recorder_text: str
    executables: tuple[str, ...]
    external: tuple[str, ...] = ()
    namespace: str = ''  # the graph's ('/arm1'), '' for the root

    @classmethod
    def of(cls, args, values: dict[str, dict[str, Any]], run_dir: Path) -> RunPlan:
        _, samples, streams = run_shape(values)
        use_ros2 = args.launcher == 'ros2' or (args.launcher == 'auto' and ros2_available())
        lock_step = values['plant']['time_mode'] == 'lock_step'
        # ros2 bag record --use-sim-time takes /clock; in a namespace the plant's is not that
        use_ros2_bag, recorder_text = choose_recorder(
            args.recorder, use_ros2 and not (args.namespace and lock_step))
        external = tuple(args.external)
        return cls(values, run_dir, samples, streams,
                   values['plant']['time_mode'] == 'lock_step', use_ros2, use_ros2_bag,
                   recorder_text,
                   (COMPOSED_EXECUTABLE,) if args.composed else
                   tuple(n for n in NODE_EXECUTABLES if n not in external), external,
                   args.namespace)

    def node_name(self, node: str) -> str:
        """A graph node's fully qualified name in this run ('/arm1/plant')."""
        return f'{self.namespace}/{node}'

    @property
    def time_mode(self) -> str:
        return self.values['plant']['time_mode']

    @property
    def bag_path(self) -> Path:
        return self.run_dir / 'bag'

    @property
    def logs(self) -> Path:
        return self.run_dir / 'logs'


class Recording:
    """This process's side of a run: the observer (the graph's required subscriber), the
    built-in recorder or none (``ros2 bag record``), the threads that spin them, and rclpy.
    On exit, what is still arriving is taken, then the bag is closed."""

    def __init__(self, plan: RunPlan) -> None:
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        from scara_smc.nodes.observer import ExperimentObserver, ObserverRunner
        from scara_smc.nodes.runtime import refusal_message, schedule_worker_threads
        from scara_smc.tools.recorder import BagRecorder
        self.plan = plan
        self.recorder = None
        self.runner = None
        # in a namespace the plant's lock-step clock is <namespace>/clock, as its nodes take it
        from scara_smc.names import CLOCK
        clock = (['--ros-args', '-r', f'{CLOCK}:={plan.namespace}{CLOCK}'] if plan.namespace
                 else [])
        rclpy.init(args=clock, signal_handler_options=SignalHandlerOptions.NO)
        try:
            self.observer = ExperimentObserver(
                plan.streams, raw=not plan.use_ros2_bag,
                on_message=None if plan.use_ros2_bag else self._record,
                use_sim_time=plan.lock_step, name=OBSERVER_NAME, namespace=plan.namespace,
                plant_name=plan.node_name('plant'))
            self.custom = {PARAMETERS_KEY: yaml.safe_dump(plan.values, sort_keys=True),
                           'scara_smc.time_mode': plan.time_mode,
                           'scara_smc.samples': str(plan.samples)}
            if not plan.use_ros2_bag:
                self.recorder = BagRecorder(plan.bag_path, self.observer, plan.streams,
                                            self.custom)
            self.runner = ObserverRunner([self.observer])
            self.scheduling = schedule_worker_threads(RECORDER, plan.values[RECORDER],
                                                      report_dir=str(plan.run_dir))
            if self.scheduling.refused:
                message = f'{RECORDER}: {refusal_message(self.scheduling)}'
                if plan.values[RECORDER]['scheduling.required']:
                    raise ExperimentError(message)
                print(f'experiment: warning: {message}', file=sys.stderr, flush=True)
        except BaseException:
            self.close()
            raise

    def _record(self, topic: str, data) -> None:
        self.recorder.write(topic, data, self.observer.receive_time_ns())

    def drain(self) -> None:
        if self.recorder is not None:
            drain(self.recorder)

    def check(self) -> None:
        """ExperimentError once writing the bag failed (a full disk)."""
        if self.recorder is not None and self.recorder.failure is not None:
            raise ExperimentError(recording_failed(self.recorder))

    def set_custom_data(self, key: str, value: str) -> None:
        self.custom[key] = value
        if self.recorder is not None:
            self.recorder.set_custom_data(key, value)

    def close(self) -> None:
        import rclpy
        self.drain()
        if self.runner is not None:
            self.runner.stop()
        if self.recorder is not None:
            self.recorder.close()
        rclpy.try_shutdown()

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class GraphChildren:
    """The node processes (and ``ros2 bag record``) of a run. On exit they are stopped, the
    plant first (see stop_children); after a failure at once, since a dead reader never
    acknowledges what the nodes would flush."""

    def __init__(self, plan: RunPlan, recording: Recording) -> None:
        from scara_smc.nodes.runtime import SUPERVISOR_ENV
        from scara_smc.runaway import REPORT_DIR_ENV
        self.recording = recording
        self.codes: dict[str, int] = {}
        env = dict(os.environ, **{SUPERVISOR_ENV: str(os.getpid()),
                                  REPORT_DIR_ENV: str(plan.run_dir)})
        plan.logs.mkdir()
        self.children = []
        try:
            for name in plan.executables:
                command = node_command(name, plan.use_ros2) + [
                    '--ros-args', '--params-file', str(plan.run_dir / 'parameters.yaml')] + (
                    ['-r', f'__ns:={plan.namespace}'] if plan.namespace else [])
                self.children.append(Child(name, command, plan.logs / f'{name}.log', env))
            if plan.use_ros2_bag:
                topics = [recording.observer.resolved_topic(s.topic) for s in plan.streams]
                command = ['ros2', 'bag', 'record', '-s', 'mcap', '-o', str(plan.bag_path)]
                if plan.lock_step:
                    command.append('--use-sim-time')
                self.children.append(Child('ros2_bag', command + topics,
                                           plan.logs / 'ros2_bag.log', env))
        except BaseException:
            self.stop(failing=True)
            raise

    def check(self) -> None:
        for child in self.children:
            child.check()

    def stop(self, failing: bool) -> None:
        self.codes = stop_children(self.children, self.recording.drain,
                                   ABORT_STOP_TIMEOUT if failing else STOP_TIMEOUT)

    def __enter__(self) -> GraphChildren:
        return self

    def __exit__(self, exc_type, *exc) -> None:
        self.stop(failing=exc_type not in (None, Interrupted))


class Supervisor:
    """What is checked on every poll while the run waits: the bag, intruders, the children."""

    def __init__(self, recording: Recording, children: GraphChildren) -> None:
        self.recording = recording
        self.children = children
        self._graph_checked = 0.0

    def __call__(self) -> None:
        self.recording.check()
        if time.monotonic() - self._graph_checked > GRAPH_CHECK_PERIOD:
            self._graph_checked = time.monotonic()
            if intruders := self.recording.observer.intruders():
                raise ExperimentError(f'intruder on the domain: {intruders}; the run is '
                                      f"stopped (ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']})")
            if runaway := runaway_reports(self.recording.plan.run_dir, self.recording.observer):
                raise ExperimentError(f'{runaway[0]}; the run is stopped')
        self.children.check()


def runaway_reports(run_dir: Path, observer=None) -> list[str]:
    """What the runaway watchdogs of the run's processes reported: their files in the run
    folder (written even when the process itself is wedged), else the nodes' /diagnostics
    (nodes started elsewhere; with an ``observer``), one line each naming the process."""
    from scara_smc.loop_verdict import reported_runaways
    from scara_smc.runaway import describe
    found = []
    for path in sorted(run_dir.glob('runaway-*.json')):
        try:
            report = json.loads(path.read_text())
            found.append(f"{report['process']}: {describe(report)}")
        except (OSError, ValueError, KeyError, TypeError):
            continue
    if not found and observer is not None:
        found = reported_runaways({status: observer.latest_status(status) or {}
                                   for status in LOOP_STATUSES})
    return found


class ParameterMismatch(ExperimentError):
    """An external node runs with other values than the run's (exit code 2)."""


def discovery_settings() -> str:
    """The discovery environment this run uses, as it is printed."""
    return ', '.join(f'{name}={os.environ[name]}' for name in (
        'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_STATIC_PEERS', 'ROS_DOMAIN_ID')
        if os.environ.get(name))


def await_external(plan: RunPlan, recording: Recording, alive: Supervisor,
                   timeout: float) -> None:
    """Wait for the external nodes on the network, compare every parameter they declare
    that is not run control with the run's values through their parameter services
    (ParameterMismatch naming the differences), then set the run control this run needs:
    required_subscriber (this run's recorder) and, on the plant, autostart false (this run
    starts it)."""
    from scara_smc.nodes.observer import GraphTimeout, set_node_parameters, wait_until
    observer = recording.observer
    names = {plan.node_name(node) for node in plan.external}

    def present() -> set[str]:
        return {f"{ns.rstrip('/')}/{name}" for name, ns in
                observer.get_node_names_and_namespaces()} & names

    try:
        wait_until(lambda: present() == names, timeout,
                   lambda: f'external node(s) not on the network after {timeout:g} s: '
                   + ', '.join(sorted(names - present())) + f' ({discovery_settings()})',
                   alive=alive)
        for node in plan.external:
            declared = parameters.definitions_for(node)
            defining = {name: value for name, value in plan.values[node].items()
                        if not declared[name].run_control}
            differences = parameter_differences(observer, plan.node_name(node), defining,
                                                timeout, alive)
            if differences:
                raise ParameterMismatch(
                    f'external {node} does not run with the run\'s parameters: '
                    + '; '.join(differences) + f' (start it with --params-file '
                    f"{plan.run_dir / 'parameters.yaml'})")
            control = {'required_subscriber': plan.values[node]['required_subscriber'],
                       **({'autostart': False} if node == 'plant' else {})}
            refused = set_node_parameters(observer, plan.node_name(node), control, timeout,
                                          alive)
            if refused:
                raise ExperimentError(f'external {node} cannot join this run: '
                                      + '; '.join(refused) + ' (start it again, then this run)')
    except GraphTimeout as error:
        raise ExperimentError(str(error)) from None


def parameter_differences(observer, node: str, expected: dict[str, Any], timeout: float,
                          alive) -> list[str]:
    """'name = value where the run has value' for each parameter of ``node`` (through its
    ~/get_parameters service) that differs from ``expected``."""
    from scara_smc.nodes.observer import node_parameters
    from scara_smc.nodes.ros_parameters import plain
    got = node_parameters(observer, node, list(expected), timeout, alive)
    return [f'{name} = {got.get(name)!r} where the run has {expected[name]!r}'
            for name in sorted(expected) if got.get(name) != plain(expected[name])]


def connect_and_start(plan: RunPlan, recording: Recording, alive: Supervisor) -> None:
    """Wait for the graph and the recorder to be connected, then start the plant."""
    from scara_smc.nodes.observer import GraphTimeout, start_experiment, wait_until
    observer = recording.observer
    try:
        wait_until(lambda: not observer.missing_connections(include_start=False),
                   CONNECT_TIMEOUT, lambda: 'graph not connected after {:g} s; no publisher '
                   'for: {}'.format(CONNECT_TIMEOUT,
                                    ', '.join(observer.missing_connections(False))),
                   alive=alive)
        if recording.recorder is not None:
            recording.recorder.open_topics(
                {s.topic: observer.resolved_topic(s.topic) for s in plan.streams})
        else:
            wait_until(lambda: _ros2_bag_subscribed(observer, plan.streams), CONNECT_TIMEOUT,
                       lambda: 'ros2 bag record did not subscribe to every topic', alive=alive)
        start_experiment(observer, CONNECT_TIMEOUT, SETTLE_TIME, alive=alive)
    except GraphTimeout as error:
        raise ExperimentError(str(error)) from None


def wait_for_completion(plan: RunPlan, recording: Recording, alive: Supervisor,
                        timeout: float, quiet: bool) -> float:
    """Show progress until the plant says the run is over (its latched ~/run_complete) and,
    in lock-step, every sample of every stream is in; the wall time it took, s."""
    from scara_smc.nodes.observer import GraphTimeout, wait_until
    observer = recording.observer
    state_topic = plan.streams[0].topic
    started = time.monotonic()
    progress = Progress(plan.samples, plan.values['plant']['period'], quiet)

    def finished() -> bool:
        progress.show(observer.count(state_topic))
        return observer.run_complete is not None and (
            not plan.lock_step or observer.samples_complete(plan.samples))

    try:
        wait_until(finished, timeout, lambda: f'not complete after {timeout:g} s: '
                   + ', '.join(f'{t} {n}' for t, n in observer.counts.items()),
                   poll=0.05, alive=alive)
    except GraphTimeout as error:
        raise ExperimentError(str(error)) from None
    finally:
        progress.close()
    wall = time.monotonic() - started
    if not plan.lock_step:
        time.sleep(SETTLE_TIME)  # let the last messages and diagnostics arrive
    return wall


def node_scheduling(recording: Recording) -> dict[str, Any]:
    """What each node's process reported it got from the kernel (its scheduling status on
    /diagnostics): a SchedulingOutcome, or the status's values if it reported none."""
    from scara_smc.realtime import SchedulingOutcome
    outcomes = {}
    for node in NODE_EXECUTABLES:
        reported = _status_values(recording.observer.latest_status(scheduling_status_name(node)))
        outcomes[node] = SchedulingOutcome.from_text(reported) if 'policy' in reported else reported
    return outcomes


def record_scheduling(recording: Recording, outcomes: dict[str, Any]) -> dict[str, dict]:
    """What each process got from the kernel (``outcomes``, node_scheduling, and this
    process's recorder threads), into the bag's custom data."""
    from scara_smc.realtime import SchedulingOutcome
    # typed as the recorder's own entry (booleans, integers), not the statuses' text
    scheduling = {node: outcome.as_dict() if isinstance(outcome, SchedulingOutcome) else outcome
                  for node, outcome in outcomes.items()}
    scheduling[RECORDER] = recording.scheduling.as_dict()
    recording.set_custom_data(SCHEDULING_KEY, yaml.safe_dump(scheduling, sort_keys=True))
    return scheduling


def warn_scheduling(outcomes: dict[str, Any]) -> None:
    """One console line per node process whose scheduling was refused or is a risk
    (``outcomes``, node_scheduling): the nodes say it in their own logs only (the
    recorder's is said on the console when it starts)."""
    from scara_smc.nodes.runtime import refusal_message
    from scara_smc.realtime import SchedulingOutcome
    for node, outcome in outcomes.items():
        if not isinstance(outcome, SchedulingOutcome):
            continue
        for message in ([refusal_message(outcome)] if outcome.refused else []) + (
                [outcome.caution()] if outcome.caution() else []):
            print(f'experiment: warning: {node}: {message}', file=sys.stderr, flush=True)


def finish_bag(plan: RunPlan, recording: Recording) -> None:
    """After the graph stopped and the bag was closed: fail on a recording error, give a
    ``ros2 bag`` bag what the built-in recorder writes itself, check the counts per stream."""
    recording.check()
    if plan.use_ros2_bag:
        if not (plan.bag_path / 'metadata.yaml').is_file():
            raise ExperimentError(f'ros2 bag record left no metadata.yaml in {plan.bag_path} '
                                  f"(log: {plan.logs / 'ros2_bag.log'})")
        add_custom_data(plan.bag_path, recording.custom)
    if recording.recorder is not None:
        check_counts(plan.streams, plan.samples, plan.lock_step, recording.recorder.counts)


def missing_messages(recording: Recording, published: dict[str, int]) -> dict[str, int]:
    """What the nodes say they ``published`` and the bag does not hold (real time: a writer's
    KEEP_LAST history overwritten before the recorder took it, after a stall)."""
    if recording.recorder is None:
        return {}
    from scara_smc.tools.recorder import missing_messages as missing
    return missing(published, recording.recorder.counts)


def run(args, values, run_dir: Path) -> dict[str, Any]:
    """Run the graph, record the bag; return run facts (samples, wall time, exit codes)."""
    from scara_smc.names import CLOCK
    plan = RunPlan.of(args, values, run_dir)
    with Recording(plan) as recording:
        if not args.quiet:
            print(f'experiment: {len(plan.executables)} process(es) '
                  f"({'ros2 run' if plan.use_ros2 else 'installed executables'}), "
                  f'{plan.time_mode}, {plan.samples} samples; {discovery_settings()}; '
                  f'recording with the {plan.recorder_text}', file=sys.stderr, flush=True)
        if plan.external:  # before this run's own nodes: an external plant cannot start yet
            print(f"experiment: waiting for the external {', '.join(plan.external)}; "
                  'start each with: ros2 run scara_smc NODE (--ros-args --params-file '
                  f"{plan.run_dir / 'parameters.yaml'} for this run's values)",
                  file=sys.stderr, flush=True)
            await_external(plan, recording, recording.check, args.external_timeout)
        with GraphChildren(plan, recording) as children:
            alive = Supervisor(recording, children)
            connect_and_start(plan, recording, alive)
            if not args.quiet:
                print('experiment: started', file=sys.stderr, flush=True)
            wall = wait_for_completion(plan, recording, alive, args.timeout, args.quiet)
            plant_status = recording.observer.latest_status(PLANT_LOOP) or {}
            controller_status = recording.observer.latest_status(CONTROLLER_LOOP) or {}
            trajectory_status = recording.observer.latest_status(TRAJECTORY_SETPOINTS) or {}
            runaway = runaway_reports(plan.run_dir, recording.observer)
            outcomes = node_scheduling(recording)
            scheduling = record_scheduling(recording, outcomes)
            warn_scheduling(outcomes)
    # the bag is closed now, with everything that was still on its way
    finish_bag(plan, recording)
    published = recording.observer.published_counts()
    missing = missing_messages(recording, published)
    recorded = dict(recording.recorder.counts) if recording.recorder else None
    return {'samples': plan.samples, 'wall_time_s': wall, 'published_counts': published,
            'missing_messages': missing,
            'real_time_factor': (plan.samples - 1) * values['plant']['period'] / wall,
            'exit_codes': children.codes, 'time_mode': plan.time_mode,
            'recorder': plan.recorder_text, 'recorded_counts': recorded,
            'plant_loop': _status_values(plant_status),
            'controller_loop': _status_values(controller_status),
            'trajectory_loop': _status_values(trajectory_status), 'runaway': runaway,
            'scheduling': scheduling, 'clock_topic': plan.namespace + CLOCK,
            'namespace': plan.namespace or '/'}


# s between the orchestrator's looks at the graph for publishers that are not the graph's
GRAPH_CHECK_PERIOD = 0.2
# a bag above this size is announced before the run starts
LARGE_BAG_BYTES = 1 << 30


def run_shape(values: dict[str, dict[str, Any]]) -> tuple[float, int, list]:
    """The run's duration (s), its number of samples and the streams its bag holds."""
    from scara_smc.nodes.observer import recorded_streams
    plant = values['plant']
    duration = build.path(values['trajectory']).duration
    streams = recorded_streams(plant['command_interface'], plant['time_mode'] == 'lock_step',
                               build.evaluation_every(plant), plant['clock_period_samples'])
    return duration, build.sample_count(plant['period'], duration) + 1, streams


def size_check(values: dict[str, dict[str, Any]], run_dir: Path, timeout: float
               ) -> tuple[str | None, str | None]:
    """Before a run: a reason to refuse it (the bag does not fit on the disk, a real-time run
    longer than ``timeout``), and a note for a large bag or a lock-step run that --timeout
    may end."""
    from scara_smc.tools.recorder import estimated_bag_bytes
    plant = values['plant']
    duration, samples, streams = run_shape(values)
    size = estimated_bag_bytes(streams, samples, len(plant['joint_names']))
    existing = next(p for p in (run_dir, *run_dir.parents) if p.exists())
    free = shutil.disk_usage(existing).free
    what = f'{duration:g} s of experiment ({samples} samples), a bag of about {size / 1e9:.2g} GB'
    if size > free:
        return f'{what}: more than the {free / 1e9:.2g} GB free in {existing}', None
    if plant['time_mode'] == 'real_time' and duration > timeout:
        return f'{what}, in real time: longer than --timeout {timeout:g} s', None
    notes = []
    if size > LARGE_BAG_BYTES:
        notes.append(f'{what} ({free / 1e9:.2g} GB free)')
    if plant['time_mode'] == 'lock_step' and duration > timeout / 2:
        notes.append(f'lock-step runs at about real time here: --timeout {timeout:g} s may end '
                     f'this {duration:g} s run first')
    return None, '; '.join(notes) or None


def check_counts(streams, samples: int, lock_step: bool, recorded: dict[str, int]) -> None:
    """What a run promises: never more messages on a per-period topic than the run has
    samples for it and, in lock-step, exactly that many. ExperimentError naming the topic."""
    for stream in streams:
        if not stream.per_period:
            continue
        count, expected = recorded.get(stream.topic, 0), stream.expected(samples)
        if count > expected:
            raise ExperimentError(
                f'{count} messages on {stream.topic} where the run has {expected} samples: '
                'another publisher on the domain '
                f"(ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')})")
        if lock_step and count < expected:
            raise ExperimentError(f'{count} messages on {stream.topic} where lock-step '
                                  f'promises {expected}: the bag is incomplete')


def recording_failed(recorder) -> str:
    """One line: why the bag stopped, and how to read what it holds."""
    error = recorder.failure
    return (f'recording failed: {error.strerror or error} ({recorder.path}); the nodes are '
            f'stopped; what was written before: bag_recover {recorder.path}')


def _status_values(status: dict | None) -> dict:
    """The key-values of a diagnostic status, without the observer's _message and _level."""
    return {k: v for k, v in (status or {}).items() if not k.startswith('_')}


def drain(recorder) -> None:
    """Keep recording until what is already on its way has arrived (writers are gone)."""
    deadline = time.monotonic() + DRAIN_TIMEOUT
    last, quiet_since = -1, time.monotonic()
    while time.monotonic() < deadline:
        total = sum(recorder.counts.values())
        if total != last:
            last, quiet_since = total, time.monotonic()
        elif time.monotonic() - quiet_since > DRAIN_QUIET:
            return
        time.sleep(0.02)


def _ros2_bag_subscribed(observer, streams) -> bool:
    for stream in streams:
        infos = observer.get_subscriptions_info_by_topic(observer.resolved_topic(stream.topic))
        if not any(i.node_name.startswith('rosbag2_recorder') for i in infos):
            return False
    return True


def main(argv: list[str] | None = None) -> int:
    """Interrupted (SIGINT, SIGTERM) before the run: one line, nothing left behind."""
    previous = {s: signal.signal(s, _raise_interrupted) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return _main(argv)
    except Interrupted as why:
        print(f'\nexperiment: interrupted ({why}) before the run started; nothing was started',
              file=sys.stderr)
        return 130
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _arguments(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog='experiment', description=__doc__.split('\n\n')[0])
    add_parameter_arguments(parser)
    parser.add_argument('--name', help='run name (default: the date and time)')
    parser.add_argument('--runs-dir', type=Path, default=Path('runs'),
                        help='folder of run folders (default: ./runs)')
    parser.add_argument('--composed', action='store_true',
                        help='run the three nodes in one process on one executor')
    parser.add_argument('--launcher', choices=['auto', 'ros2', 'executables'], default='auto',
                        help='how to start nodes (auto: ros2 run when available)')
    parser.add_argument('--recorder', choices=['auto', 'builtin', 'ros2bag'], default='auto',
                        help='auto: ros2 bag record when ros2 is used, else the built-in one')
    parser.add_argument('--timeout', type=at_least(0.001, float), default=600.0,
                        help='wall-clock limit of the run once started, s (default 600)')
    parser.add_argument('--external', type=_external_nodes, default=(), metavar='NODE[,NODE]',
                        help='nodes that run elsewhere (another host), started there with '
                             "the run's parameters.yaml; experiment starts the rest, waits "
                             'for them and checks their parameters')
    parser.add_argument('--external-timeout', type=at_least(0.001, float), default=120.0,
                        help='s to wait for the external nodes (default 120)')
    parser.add_argument('--namespace', type=_namespace, default='', metavar='NS',
                        help="the graph's ROS namespace (its nodes started with -r __ns:=/NS, "
                             'the lock-step clock /NS/clock): several runs share one domain, '
                             'each in a namespace of its own')
    parser.add_argument('--no-report', action='store_true', help='record only')
    parser.add_argument('--no-animation', action='store_true',
                        help='report without animation.gif (for long runs)')
    parser.add_argument('--quiet', action='store_true', help='no progress output')
    return parser.parse_args(argv)


def _namespace(text: str) -> str:
    """'/arm1' from 'arm1' or '/arm1' (a ROS namespace: tokens of letters, digits and _,
    not starting with a digit); '' for the root."""
    name = '/' + text.strip('/')
    if name == '/':
        return ''
    if not re.fullmatch(r'(/[A-Za-z_][A-Za-z0-9_]*)+', name):
        raise argparse.ArgumentTypeError(f'{text!r}: not a ROS namespace (tokens of letters, '
                                         'digits and _ separated by /, none starting with a '
                                         'digit)')
    return name


def _external_nodes(text: str) -> tuple[str, ...]:
    nodes = tuple(n.strip() for n in text.split(',') if n.strip())
    unknown = [n for n in nodes if n not in NODE_EXECUTABLES]
    if unknown or not nodes:
        raise argparse.ArgumentTypeError(
            f"{', '.join(unknown) or text!r}: not a node of the graph; nodes: "
            + ', '.join(NODE_EXECUTABLES))
    return nodes


class Refused(Exception):
    """The run cannot start; the text says why (exit code 2)."""


def _prepare(args) -> tuple[dict[str, dict[str, Any]], Path]:
    """The run's values and its new folder with parameters.yaml, or Refused."""
    try:
        values = as_run(resolve(args.params_file, dict(args.overrides)), args.namespace)
    except (parameters.ParameterError, FileNotFoundError) as error:
        raise Refused(str(error)) from None
    if args.namespace and args.recorder == 'ros2bag' and values['plant']['time_mode'] == \
            'lock_step':
        raise Refused("--recorder ros2bag and --namespace exclude each other in lock-step (ros2 "
                      "bag record --use-sim-time reads /clock; the plant's clock is "
                      f'{args.namespace}/clock): use --recorder builtin')
    run_dir = args.runs_dir / (args.name or datetime.datetime.now().strftime('%Y%m%d-%H%M%S'))
    if run_dir.exists():
        raise Refused(f'{run_dir} exists; choose another --name')
    problem, note = size_check(values, run_dir, args.timeout)
    if problem:
        raise Refused(problem)
    if note and not args.quiet:
        print(f'experiment: {note}', file=sys.stderr)
    try:
        lock_given_domain_id(namespace=args.namespace)
    except (DomainInUse, ValueError) as error:  # held by another run, or not a domain id
        raise Refused(str(error)) from None
    try:
        run_dir.mkdir(parents=True)
        write_parameter_file(values, run_dir / 'parameters.yaml', args.namespace)
    except OSError as error:
        raise Refused(f'cannot write the run folder {run_dir}: '
                      f'{error.strerror or error}') from None
    return values, run_dir


def loop_verdict(values: dict[str, dict[str, Any]], facts: dict[str, Any]) -> list[str]:
    """What failed in the run's loop (scara_smc.loop_verdict); empty when it held."""
    from scara_smc.loop_verdict import LoopCriteria, loop_failures
    return loop_failures(LoopCriteria.of(values['plant']), facts['time_mode'] == 'real_time',
                         facts['plant_loop'], facts['controller_loop'], facts['runaway'])


def _report(args, run_dir: Path, facts: dict[str, Any], values) -> int:
    """run.json, the warnings of the run, then the report; the exit code."""
    failures = facts['loop_failures'] = loop_verdict(values, facts)
    (run_dir / 'run.json').write_text(json.dumps(facts, indent=2) + '\n')
    if facts['missing_messages']:
        from scara_smc.nodes.qos import REAL_TIME_HISTORY_DEPTH
        print('experiment: warning: the bag misses messages the nodes published (real time '
              f'keeps the last {REAL_TIME_HISTORY_DEPTH} per topic for a subscriber that falls '
              'behind): '
              + ', '.join(f'{t} {n}' for t, n in facts['missing_messages'].items()),
              file=sys.stderr)
    failed = {n: c for n, c in facts['exit_codes'].items() if c != 0}
    if failed:
        print(f'experiment: node(s) exited with errors: {failed} (logs in {run_dir}/logs)',
              file=sys.stderr)
        return 1
    verdict = ('experiment: the loop failed: ' + '; '.join(failures)
               + f' (run.json in {run_dir})') if failures else ''
    if args.no_report:
        print(f'experiment: bag in {run_dir / "bag"}')
        if verdict:
            print(verdict, file=sys.stderr)
        return 1 if failures else 0
    from scara_smc.tools.report import summary_lines, write_report
    try:
        result = write_report(run_dir / 'bag', run_dir, extra={'run': facts},
                              animation=not args.no_animation)
    except ValueError as error:  # a bag that holds no run to measure
        print(f'experiment: no report: {error}', file=sys.stderr)
        if verdict:
            print(verdict, file=sys.stderr)
        return 1
    print(f"experiment: {facts['samples']} samples in {facts['wall_time_s']:.2f} s "
          f"({facts['real_time_factor']:.2f}x real time)")
    for line in summary_lines(result):
        print('  ' + line)
    print(f'  outputs: {run_dir}/ (report.md, metrics.json, fig4..fig8 PNG, bag/, logs/)')
    if verdict:
        print(verdict, file=sys.stderr)
    return 1 if failures else 0


def _main(argv: list[str] | None) -> int:
    args = _arguments(argv)
    if args.external and args.composed:
        print('experiment: --external and --composed exclude each other', file=sys.stderr)
        return 2
    try:
        values, run_dir = _prepare(args)
    except Refused as why:
        print(f'experiment: {why}', file=sys.stderr)
        return 2
    use_localhost_ros(os.environ)
    use_discovery_profile(os.environ)
    remove_stale_shm_segments()
    try:
        facts = run(args, values, run_dir)
    except ParameterMismatch as error:
        print(f'\nexperiment: {error}', file=sys.stderr)
        return 2
    except Interrupted as why:
        bag = run_dir / 'bag'
        what = ('bag closed' if (bag / 'metadata.yaml').is_file() else
                'the bag was cut (bag_recover reads it)' if bag.exists() else 'no bag written')
        print(f'\nexperiment: interrupted ({why}); children stopped, {what}: {run_dir}',
              file=sys.stderr)
        return 130
    except ExperimentError as error:
        print(f'\nexperiment: {error}', file=sys.stderr)
        write_failure(run_dir, str(error))
        return 1
    try:
        return _report(args, run_dir, facts, values)
    except Interrupted as why:
        print(f'\nexperiment: interrupted ({why}) while writing the report; the run and its '
              f'bag are complete: report {run_dir / "bag"} -o {run_dir} writes it again',
              file=sys.stderr)
        return 130


def write_failure(run_dir: Path, failure: str) -> None:
    """run.json of a run that stopped early: why, and what the watchdogs reported."""
    try:
        (run_dir / 'run.json').write_text(json.dumps(
            {'failure': failure, 'loop_failures': [failure],
             'runaway': runaway_reports(run_dir)}, indent=2) + '\n')
    except OSError:
        pass


if __name__ == '__main__':
    raise SystemExit(main())
