"""Helpers to run the node graph in tests: processes, a parameter file, an observer."""
from __future__ import annotations

import os
import signal
import subprocess
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import yaml

from scara_smc.experiment.graph_calls import GraphTimeout, ObserverRunner, wait_until
from scara_smc.experiment.observer import ExperimentObserver, start_experiment
from scara_smc.install import executable
from scara_smc.names import COMMAND_TOPICS
from scara_smc.nodes.process_node import SUCCESS
from scara_smc.nodes.streams import experiment_streams

# the package's executables, found as ROS finds them (a colcon install's lib/scara_smc, a
# virtual environment's bin)
BIN = executable('experiment').parent
HELPERS = Path(__file__).resolve().parent / 'helpers'


def installed_distribution(site: Path, name: str, modules, entry_points: str,
                           env: dict[str, str]) -> dict[str, str]:
    """``env`` with ``modules`` (files of test/helpers) installed in ``site`` as the
    distribution ``name`` would leave them: beside its dist-info, whose entry_points.txt is
    ``entry_points``, on PYTHONPATH."""
    import shutil
    for module in modules:
        shutil.copy(HELPERS / module, site)
    info = site / f'{name}-0.1.dist-info'
    info.mkdir()
    (info / 'METADATA').write_text(f'Metadata-Version: 2.1\nName: {name.replace("_", "-")}\n'
                                   'Version: 0.1\n')
    (info / 'entry_points.txt').write_text(entry_points)
    return {**env, 'PYTHONPATH': os.pathsep.join(filter(None, [str(site),
                                                               env.get('PYTHONPATH')]))}


# a tool refusing a short input must not need more than this (the imports of numpy,
# matplotlib and rclpy take about 0.3-0.6 GiB of address space)
CHILD_MEMORY_LIMIT_BYTES = 3 << 30


def bounded_memory() -> None:
    """preexec_fn for a tool run on a crafted input: its address space is bounded, so an
    input that makes it allocate without end fails the test instead of the machine."""
    import resource
    resource.setrlimit(resource.RLIMIT_AS, (CHILD_MEMORY_LIMIT_BYTES, CHILD_MEMORY_LIMIT_BYTES))


def children_of(pid: int) -> list[int]:
    """Pids of the processes whose parent is ``pid``."""
    found = []
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            try:
                status = (entry / 'status').read_text()
            except OSError:
                continue
            ppid = next(line.split()[1] for line in status.splitlines()
                        if line.startswith('PPid:'))
            if int(ppid) == pid:
                found.append(int(entry.name))
    return found


def configured(node):
    """A node built in the test's process, configured (and, but for the plant, activated) as
    its process's autostart would: the node for the test to drive."""
    assert node.request_transition('configure', 'the test') == SUCCESS, node.configure_error
    if node.activates_itself:
        assert node.request_transition('activate', 'the test') == SUCCESS
    return node


def descendants_of(pid: int) -> list[int]:
    """Pids of every process below ``pid``: its children, theirs, and so on (a node that
    experiment starts through ``ros2 run`` is a grandchild)."""
    found, frontier = [], [pid]
    while frontier:
        below = [child for parent in frontier for child in children_of(parent)]
        found += below
        frontier = below
    return found


def executable_name(pid: int) -> str:
    """The name of the executable a process runs: its script's for a Python interpreter
    ('plant' for python .../bin/plant), '' once it is gone."""
    try:
        argv = (Path('/proc') / str(pid) / 'cmdline').read_bytes().decode().split('\0')
    except OSError:
        return ''
    script = argv[1] if Path(argv[0]).name.startswith('python') and len(argv) > 1 else argv[0]
    return Path(script).name


def node_processes(pid: int, names=('plant', 'trajectory', 'controller')) -> dict[str, int]:
    """name -> pid of the processes below ``pid`` that run one of the node executables
    ``names`` (started directly or through ``ros2 run``, whose own process is not one). A
    real-time node's own forks (its runaway watchdog and the watchdog's canary) run the same
    executable one level below it: the node is the one nearest ``pid``."""
    found: dict[str, int] = {}
    for child in descendants_of(pid):  # nearest first
        if (name := executable_name(child)) in names:
            found.setdefault(name, child)
    return found


def alive(pid: int) -> bool:
    """True while ``pid`` runs (a zombie counts as gone)."""
    try:
        state = (Path('/proc') / str(pid) / 'status').read_text()
    except OSError:
        return False
    return '\nState:\tZ' not in state
SEPARATE = ('plant', 'trajectory', 'controller')


def real_time_observer_runner(observer):
    """An ObserverRunner whose threads run as the experiment's recorder does in real time
    (SCHED_FIFO below the loop, the ``recorder`` section): the loop's real-time processes
    must not starve the test's own observer on a loaded machine. The main thread, and so
    every process the test starts, keeps normal scheduling."""
    from scara_smc.nodes.runtime import schedule_worker_threads
    from scara_smc.params import parameters
    runner = ObserverRunner([observer])
    schedule_worker_threads('recorder', parameters.node_values(
        'recorder', overrides={'time_mode': 'real_time'}))
    return runner


def parameter_file(path: Path, shared: dict | None = None, **nodes: dict) -> Path:
    """A ROS parameter file with ``shared`` under /** and one section per node keyword."""
    body = {'/**': {'ros__parameters': {'required_subscriber': '/experiment_observer',
                                        **(shared or {})}}}
    for node, values in nodes.items():
        body[node] = {'ros__parameters': values}
    path.write_text(yaml.safe_dump(body))
    return path


class GraphProcesses:
    """Node processes, each in its own process group; stopped with SIGINT, then SIGKILL.

    ``extra_args``: more ROS arguments per executable (remaps, -p); ``prefix``: a command the
    executables run under (prlimit, setpriv)."""

    def __init__(self, executables, params_file: Path, log_dir: Path,
                 extra_args: dict[str, list[str]] | None = None, prefix=()) -> None:
        self.procs = {}
        for name in executables:
            log = open(log_dir / f'{name}.log', 'w')
            self.procs[name] = subprocess.Popen(
                [*prefix, str(BIN / name), '--ros-args', '--params-file', str(params_file),
                 *(extra_args or {}).get(name, [])],
                stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        self.log_dir = log_dir

    def check_alive(self) -> None:
        for name, proc in self.procs.items():
            if proc.poll() is not None:
                raise RuntimeError(f'{name} exited with {proc.returncode}:\n' + self.log(name))

    def log(self, name: str) -> str:
        return (self.log_dir / f'{name}.log').read_text()

    def stop(self, timeout: float = 15.0) -> dict:
        """SIGINT, then SIGKILL after ``timeout`` s: more than a node's flush at exit (3 s),
        so that a node still waiting for an acknowledgement is not counted as failed. A node
        that has not exited by then first gets the signal on which it writes its threads'
        stacks to its log (as ``experiment`` does), so that its log says where it hung."""
        from scara_smc.experiment.processes import kill_with_stacks
        for proc in self.procs.values():
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
        codes = {}
        for name, proc in self.procs.items():
            try:
                codes[name] = proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                codes[name] = kill_with_stacks(proc)
        return codes

    def failed_logs(self, codes: dict) -> str:
        """The end of the log of each node whose exit code is not 0 (for an assertion)."""
        return '\n'.join(f'--- {name} (exit {code}):\n{self.log(name)[-4000:]}'
                         for name, code in codes.items() if code != 0)


@contextmanager
def running_graph(executables, params_file: Path, log_dir: Path):
    graph = GraphProcesses(executables, params_file, log_dir)
    try:
        yield graph
    finally:
        graph.stop()


def run_experiment(executables, params_file: Path, log_dir: Path, samples: int,
                   command_interface: str = 'joint_state', timeout: float = 120.0):
    """Run the graph to completion; return the observer's messages by topic and exit codes."""
    observer = ExperimentObserver(experiment_streams(command_interface, lock_step=True))
    runner = ObserverRunner([observer])
    graph = GraphProcesses(executables, params_file, log_dir)
    try:
        start_experiment(observer, connect_timeout=30.0, settle=0.2, alive=graph.check_alive)
        command_topic = COMMAND_TOPICS[command_interface]
        wait_until(lambda: observer.count(command_topic) >= samples, timeout,
                   lambda: f'{observer.counts} after {timeout} s', alive=graph.check_alive)
        wait_until(lambda: all(n >= samples for n in observer.counts.values()), 10.0,
                   lambda: f'incomplete: {observer.counts}; ' + missing_stamps(observer))
    finally:
        codes = graph.stop()
        runner.stop()
        observer.destroy_node()
    return observer.messages, codes


def missing_stamps(observer) -> str:
    """Which sample stamps (ms) each stamped stream lacks, for a failure message."""
    from scara_smc.nodes.messages import to_ns
    report = []
    for topic, msgs in observer.messages.items():
        stamps = [to_ns(m.header.stamp) // 1_000_000 for m in msgs if hasattr(m, 'header')]
        if stamps:
            gaps = sorted(set(range(max(stamps) + 1)) - set(stamps))
            report.append(f'{topic}: {len(gaps)} missing {gaps[:5]}...{gaps[-5:]}')
    return '; '.join(report)


def joint_arrays(messages, field: str) -> np.ndarray:
    return np.array([list(getattr(m, field)) for m in messages])


def xy(messages, attribute: str) -> np.ndarray:
    out = []
    for m in messages:
        v = m
        for part in attribute.split('.'):
            v = getattr(v, part)
        out.append((v.x, v.y))
    return np.array(out)


def runaway_text(observer) -> str:
    """What a runaway watchdog of the graph reported on /diagnostics ('' if none): on a host
    too slow for the 1 ms loop the real-time processes are demoted and say so, which is the
    bounded outcome a real-time test accepts there instead of a loop that runs."""
    from scara_smc.names import LOOP_STATUSES
    from scara_smc.rt.loop_verdict import reported_runaways
    found = reported_runaways({status: observer.latest_status(status) or {}
                               for status in LOOP_STATUSES})
    return found[0] if found else ''


def commands_or_runaway(observer, count: int, timeout: float, alive=None) -> str:
    """Wait until more than ``count`` commands arrived or a watchdog reported a runaway;
    the runaway's text ('' when the commands came)."""
    wait_until(lambda: observer.count('joint_commands') > count or bool(runaway_text(observer)),
               timeout, lambda: 'no commands', alive=alive)
    return runaway_text(observer)


def answered(ask, attempts: int, what: str, after_lost=None):
    """``ask()``'s answer, asking again when it times out (GraphTimeout): Fast DDS may send a
    service's response before it has matched a new client's response reader ('failed to
    send response'), and that response is lost. ``after_lost()`` runs after each lost one
    (clean up, check the server is alive). GraphTimeout naming ``what`` after ``attempts``."""
    for attempt in range(attempts):
        try:
            return ask(attempt)
        except GraphTimeout:
            if after_lost is not None:
                after_lost()
    raise GraphTimeout(f'{what} unanswered after {attempts} calls')
