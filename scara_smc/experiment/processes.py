"""The run's processes: the nodes (and ``ros2 bag record``) started, watched and
stopped, and what the runaway watchdogs reported."""
from __future__ import annotations

import contextlib
import functools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Iterator

from scara_smc import registry
from scara_smc.experiment.plan import ExperimentError, RunPlan
from scara_smc.experiment.recording import STOPPED_RUN_DRAIN_TIMEOUT, Recording
from scara_smc.names import LOOP_STATUSES, STACKS_SIGNAL

# s each stop (the plant's, then the others') may take before SIGKILL: at the end of a run,
# more than the nodes' flush at exit (scara_smc.nodes.runtime); after a failure or Ctrl-C
# what is still unsent no longer matters, and the whole stop fits in the 5 s a user waits
STOP_TIMEOUT = 20.0
ABORT_STOP_TIMEOUT = 2.0
STACKS_WAIT = 0.5  # s for a node that has not exited to write its stacks, before SIGKILL
# s between the orchestrator's looks at the graph for publishers that are not the graph's
GRAPH_CHECK_PERIOD = 0.2


def kill_with_stacks(proc: subprocess.Popen) -> int:
    """End a node's process group that did not exit when asked: first the signal on which a
    node writes its threads' stacks to its log (STACKS_SIGNAL), STACKS_WAIT s for it, then
    SIGKILL; the exit code."""
    try:
        os.killpg(proc.pid, STACKS_SIGNAL)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=STACKS_WAIT)
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:  # it exited meanwhile
        pass
    return proc.wait()


class Interrupted(BaseException):
    """SIGINT or SIGTERM (``signum``: which; scara_smc.entry delivers it again when Python
    drops it). A BaseException, as KeyboardInterrupt: no ``except Exception`` on the way
    (a library's, the bag reader's) takes it for an error of its own."""

    def __init__(self, name: str, signum: int | None = None):
        super().__init__(name)
        self.signum = signum


def raise_interrupted(signum, frame):
    raise Interrupted(signal.Signals(signum).name, signum)


@contextlib.contextmanager
def interrupts_held() -> Iterator[None]:
    """SIGINT and SIGTERM held until the block ends, then handled as they would have been:
    for work on the main thread that must not be cut in half (the bag's topic registration,
    whose half-registered state another thread would write into)."""
    held: list[int] = []
    previous = {s: signal.signal(s, lambda signum, _: held.append(signum))
                for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if held:
        signal.raise_signal(held[0])


def node_command(executable: str, use_ros2: bool) -> list[str]:
    """How to start one of the executables of the graph (a registered node's with its
    package's, scara_smc.registry) or of this package."""
    if use_ros2:
        package = (registry.node(executable).package if executable in registry.node_names()
                   else registry.PACKAGE)
        return ['ros2', 'run', package, executable]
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
        self._asked_to_stop: float | None = None  # monotonic time of the SIGINT, s
        self.killed_after: float | None = None
        self._stream = open(log, 'w')
        self.proc = subprocess.Popen(command, stdout=self._stream, stderr=subprocess.STDOUT,
                                     env=env, start_new_session=True)

    def check(self) -> None:
        """ExperimentError if the process has exited: its first line says why, as the
        node's last error log line does (an intruder it caught, a refused parameter),
        then the end of its log."""
        code = self.proc.poll()
        if code is not None:
            lines = self.log.read_text().strip().splitlines()
            errors = [line for line in lines if line.startswith(('[ERROR]', '[FATAL]'))]
            why = ': ' + errors[-1].split(']: ', 1)[-1] if errors else ''
            raise ExperimentError(f'{self.name} exited with code {code}{why} (log: {self.log})'
                                  + ''.join(f'\n  | {line}' for line in lines[-5:]))

    def interrupt(self) -> None:
        self._asked_to_stop = time.monotonic()
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGINT)  # the whole group: ros2 run too
            except ProcessLookupError:
                pass

    def wait(self, timeout: float) -> int:
        """The exit code, after at most ``timeout`` s; then the signal on which a node
        writes its threads' stacks to its log (names.STACKS_SIGNAL), and SIGKILL
        (``killed_after`` says how long after the SIGINT, s)."""
        try:
            code = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            code = kill_with_stacks(self.proc)
            self.killed_after = time.monotonic() - (self._asked_to_stop or time.monotonic())
        self._stream.close()
        return code


def stop_children(children: list[Child], drain=None, timeout: float = STOP_TIMEOUT
                  ) -> dict[str, int]:
    """Stop the first child (the plant, which drives the loop), let ``drain`` take what the
    others still have to deliver, then stop the rest together; each gets ``timeout`` s to
    exit before SIGKILL. Without a ``drain`` (nothing more to come) all stop together."""
    codes: dict[str, int] = {}
    if not children:
        return codes
    first, rest = children[0], children[1:]
    first.interrupt()
    if drain is not None:
        codes[first.name] = first.wait(timeout)
        drain()
    for child in rest:
        child.interrupt()
    deadline = time.monotonic() + timeout
    for child in children:
        if child.name not in codes:
            codes[child.name] = child.wait(max(deadline - time.monotonic(), 0.0))
    return {child.name: codes[child.name] for child in children}


def killed_line(child: Child) -> str:
    """What is said of a child that had to be killed (it had not exited when asked)."""
    return (f'experiment: {child.name} had not exited {child.killed_after:.1f} s after it was '
            f'asked to stop: killed (SIGKILL); its log: {child.log}')


class GraphChildren:
    """The node processes (and ``ros2 bag record``) of a run. On exit they are stopped: the
    plant first while answers may still be on their way (see stop_children), all together
    once a lock-step run has every sample of every stream in; after a failure at once, since
    a dead reader never acknowledges what the nodes would flush."""

    def __init__(self, plan: RunPlan, recording: Recording) -> None:
        from scara_smc.nodes.runtime import SUPERVISOR_ENV
        from scara_smc.rt.runaway import REPORT_DIR_ENV
        self.recording = recording
        self.codes: dict[str, int] = {}
        self.all_answered = False  # set once every sample of every stream is recorded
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

    def stop(self, failing: bool, interrupted: bool = False) -> None:
        """Stop the children: at the end of a run (both false), after a failure
        (``failing``), or on Ctrl-C or SIGTERM (``interrupted``: within ABORT_STOP_TIMEOUT
        s of each stop and STOPPED_RUN_DRAIN_TIMEOUT s of drain, killed lines printed)."""
        # the drain between the plant and the rest is for the answers still on their way; a
        # lock-step run that completed has every sample of every stream in the recorder
        stopped_early = failing or interrupted
        drain: Callable[[], None] | None = None
        if stopped_early:
            drain = functools.partial(self.recording.drain, STOPPED_RUN_DRAIN_TIMEOUT)
        elif not self.all_answered:
            drain = self.recording.drain
        self.codes = stop_children(self.children, drain,
                                   ABORT_STOP_TIMEOUT if stopped_early else STOP_TIMEOUT)
        for child in self.children:
            if child.killed_after is not None and not failing:  # (after a failure: expected)
                print(killed_line(child), file=sys.stderr, flush=True)

    def __enter__(self) -> GraphChildren:
        return self

    def __exit__(self, exc_type, *exc) -> None:
        self.stop(failing=exc_type not in (None, Interrupted),
                  interrupted=exc_type is Interrupted)


# s a failing run waits for a lifecycle event that would explain its failure: on a host
# three times slower with a busy process per core, a foreign deactivation's event came more
# than 1 s after the intruder it let in
FOREIGN_EVENT_WAIT = 3.0


class Supervisor:
    """What is checked on every poll while the run waits: the bag, intruders, the children."""

    def __init__(self, recording: Recording, children: GraphChildren) -> None:
        self.recording = recording
        self.children = children
        self._graph_checked = 0.0

    def __call__(self) -> None:
        transitions = self.recording.observer.transitions
        if foreign := transitions.foreign():
            raise ExperimentError(f'{foreign[0]}; the run is stopped')
        try:
            self._check()
        except ExperimentError as error:
            # a takeover (a node deactivated, another process commanding in its place) shows
            # as an intruder or a node's failure too, which may arrive before the transition's
            # event: the transition is the cause, named first
            if transitions.seen_foreign(FOREIGN_EVENT_WAIT):
                raise ExperimentError(f'{transitions.foreign()[0]}; the run is stopped '
                                      f'(then: {error})') from None
            raise

    def _check(self) -> None:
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
    from scara_smc.rt.loop_verdict import reported_runaways
    from scara_smc.rt.runaway import describe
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
