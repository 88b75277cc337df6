"""Real-time scheduling, the deadline clock and the bounded statistics, for real.

Scheduling is exercised on the kernel of this machine: the tests run as root here (CAP_SYS_NICE),
and the refusal path drops that capability and the rtprio limit in a child process.
"""
import os
import random
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from graph_support import (
    BIN,
    GraphProcesses,
    answered,
    commands_or_runaway,
    parameter_file,
    real_time_observer_runner,
    runaway_text,
)

from scara_smc.nodes.command_line import command_line_values
from scara_smc.nodes.ros_env import without_domain_id
from scara_smc.params import definitions, parameters
from scara_smc.params.node_parameters import typed
from scara_smc.rt import loop_statistics, process_requests, realtime
from scara_smc.rt.process_threads import ProcessThreads

CAN_SET_FIFO = True
try:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
except PermissionError:
    CAN_SET_FIFO = False
needs_fifo = pytest.mark.skipif(not CAN_SET_FIFO, reason='no CAP_SYS_NICE or rtprio limit')

# helper programs, each a process of its own
HELPERS = Path(__file__).resolve().parent / 'helpers'


# --- the ROS-free pieces ------------------------------------------------------------------

@pytest.mark.parametrize('text, cpus', [('', ()), ('0', (0,)), ('0,1', (0, 1)),
                                        ('1-3,0', (0, 1, 2, 3)), (' 2 , 2 ', (2,))])
def test_cpu_lists_parse_as_linux_writes_them(text, cpus):
    assert realtime.parse_cpu_list(text) == cpus


@pytest.mark.parametrize('text', ['a', '1-', '-1', '3-1', '0;1'])
def test_bad_cpu_lists_are_refused(text):
    with pytest.raises(ValueError):
        realtime.parse_cpu_list(text)


def test_deadlines_are_absolute_and_missed_periods_are_skipped_not_replayed():
    clock = realtime.DeadlineClock(period_ns=1_000_000, spin_margin_ns=150_000)
    clock.start(now_ns=5_000_000)
    assert clock.deadline_ns() == 6_000_000
    # woken 0.3 ms late: the next deadline stays on the grid (no drift)
    assert clock.advance(6_300_000) == (1, 0)
    assert clock.deadline_ns() == 7_000_000
    # woken after deadlines 2, 3 and 4 had passed: run period 4 once, count 2 and 3 missed
    assert clock.advance(9_100_000) == (4, 2)
    assert clock.missed == 2 and clock.deadline_ns() == 10_000_000


def test_waiting_sleeps_to_the_guard_band_and_returns_at_the_deadline():
    period = 2_000_000
    clock = realtime.DeadlineClock(period_ns=period, spin_margin_ns=300_000)
    asked = []

    def sleep(seconds):
        asked.append(seconds)
        time.sleep(seconds)

    clock.start()
    for _ in range(5):
        woke = clock.wait(sleep)
        assert woke >= clock.deadline_ns()
        clock.advance(woke)
    # the sleeps never reach into the guard band in front of a deadline
    assert asked and max(asked) <= (period - 300_000) * 1e-9


def test_histogram_percentiles_bound_the_exact_ones_within_a_bin():
    rng = random.Random(3)
    values = [rng.expovariate(1 / 300.0) for _ in range(20000)]
    histogram = loop_statistics.Histogram(bin_width=5.0, limit=5000.0)
    for v in values:
        histogram.record(v)
    for p in (50, 99, 99.9):
        exact = float(np.percentile(values, p, method='inverted_cdf'))
        assert exact <= histogram.percentile(p) <= exact + 5.0
    assert histogram.maximum == max(values)
    assert histogram.mean == pytest.approx(np.mean(values))
    assert histogram.std == pytest.approx(np.std(values), rel=1e-6)


_LOCK_ORDER = """
import os
from scara_smc.rt import realtime
policies = []
class Libc:  # mlockall stands in: the order and the count are what is checked
    def mlockall(self, flags):
        policies.append(os.sched_getscheduler(0))
        return 0
realtime._libc = Libc
request = realtime.SchedulingRequest(policy='fifo', priority=5, lock_memory=True)
first = realtime.apply_scheduling(request)
held = os.sched_getscheduler(0)
os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
second = realtime.apply_scheduling(request, realtime.thread_ids())
os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
print(repr((policies, held, first.refused + second.refused)))
"""


def test_memory_is_locked_once_and_before_the_real_time_policy():
    """mlockall faults in every mapped page: tens of ms of kernel time that, under the
    real-time policy, no normal process could preempt; a second call only walks the pages
    again (MCL_FUTURE has locked every later mapping)."""
    result = subprocess.run([sys.executable, '-c', _LOCK_ORDER], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    policies, held, refused = eval(result.stdout)  # noqa: S307 (our own script's output)
    if refused:
        pytest.skip(f'real-time scheduling refused here: {refused}')
    assert held == os.SCHED_FIFO  # the request was applied
    assert policies == [os.SCHED_OTHER]  # locked once, before the policy


# --- parameters -------------------------------------------------------------------------------

def test_auto_scheduling_follows_the_time_mode():
    lock_step = parameters.graph_values()
    real_time = parameters.graph_values(overrides={'time_mode': 'real_time'})

    def request(values, node):
        return process_requests.scheduling_request(typed(node, values[node]), node)

    for node in definitions.NODE_NAMES:
        asked = request(lock_step, node)  # left alone
        assert (asked.policy, asked.cpus, asked.lock_memory, asked.idle_poll) == (
            'other', (), False, False)
        asked = request(real_time, node)
        assert asked.policy == 'fifo' and asked.lock_memory
    priorities = {n: request(real_time, n).priority for n in definitions.NODE_NAMES}
    assert priorities['plant'] > priorities['controller'] > priorities['trajectory']
    if len(realtime.available_cpus()) >= 2:  # plant and controller never share a core
        assert request(real_time, 'plant').cpus != request(real_time, 'controller').cpus


def test_the_command_line_resolves_as_rcl_does(tmp_path):
    params = tmp_path / 'p.yaml'
    params.write_text(yaml.safe_dump({
        '/**': {'ros__parameters': {'time_mode': 'real_time',
                                    'scheduling': {'priority': 40}}},
        'arm_plant': {'ros__parameters': {'scheduling': {'priority': 60}}}}))
    base = ['plant', '--ros-args', '--params-file', str(params)]
    assert command_line_values('plant', base)['scheduling.priority'] == 40
    # -p beats the file's wildcard, and the node's own section beats -p (ros2/rclcpp#953)
    with_p = base + ['-p', 'scheduling.priority:=50']
    assert command_line_values('plant', with_p)['scheduling.priority'] == 50
    renamed = with_p + ['-r', '__node:=arm_plant']
    assert command_line_values('plant', renamed)['scheduling.priority'] == 60
    assert command_line_values('plant', renamed)['time_mode'] == 'real_time'


BAD_SCHEDULING = [('scheduling.policy:=turbo', 'scheduling.policy'),
                  ('scheduling.priority:=0', 'scheduling.priority'),
                  ('scheduling.priority:=100', 'scheduling.priority'),
                  (f"scheduling.cpus:='{os.cpu_count()}'", 'scheduling.cpus'),
                  ("scheduling.cpus:='0-x'", 'scheduling.cpus'),
                  ('scheduling.lock_memory:=sometimes', 'scheduling.lock_memory')]


@pytest.mark.parametrize('argument, name', BAD_SCHEDULING)
def test_bad_scheduling_stops_the_node_in_one_line_with_exit_code_2(argument, name):
    proc = subprocess.run([str(BIN / 'plant'), '--ros-args', '-p', 'time_mode:=real_time',
                           '-p', argument], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and f"parameter '{name}'" in lines[0], proc.stderr


# --- the kernel -------------------------------------------------------------------------------

def _start_plant(tmp_path, prefix=(), **plant_values):
    """A real-time plant alone (autostart: configured, waiting for its graph): its process,
    its log."""
    params = parameter_file(tmp_path / 'p.yaml', {'time_mode': 'real_time',
                                                  'diagnostics_period': 0.2},
                            plant=plant_values)
    graph = GraphProcesses(['plant'], params, tmp_path, prefix=prefix)
    return graph.procs['plant'], tmp_path / 'plant.log', graph


def _wait_for_log(proc, log: Path, text: str, timeout: float = 30.0) -> str:
    deadline = time.monotonic() + timeout
    while text not in log.read_text():
        assert proc.poll() is None, log.read_text()
        assert time.monotonic() < deadline, log.read_text()
        time.sleep(0.05)
    return log.read_text()


UNPRIVILEGED = ['prlimit', '--rtprio=0', '--memlock=65536', '--', 'setpriv',
                '--inh-caps=-sys_nice,-ipc_lock', '--bounding-set=-sys_nice,-ipc_lock']
needs_setpriv = pytest.mark.skipif(not (shutil.which('setpriv') and shutil.which('prlimit')),
                                   reason='setpriv/prlimit (util-linux) not installed')


@needs_setpriv
def test_a_refused_request_warns_naming_the_parameter_and_the_node_runs_on(tmp_path):
    proc, log, graph = _start_plant(tmp_path, UNPRIVILEGED)
    try:
        text = _wait_for_log(proc, log, 'scheduling refused')
        warning = next(line for line in text.splitlines() if 'scheduling refused' in line)
        assert 'scheduling.policy' in warning and 'limits.conf' in warning
        assert 'cap_sys_nice' in warning and 'WARN' in warning
        _wait_for_log(proc, log, 'waiting to start for')
        assert os.sched_getscheduler(proc.pid) == os.SCHED_OTHER  # it runs on as it is
    finally:
        assert graph.stop(timeout=20) == {'plant': 0}


@needs_setpriv
def test_experiment_says_each_node_whose_scheduling_was_refused(tmp_path):
    """The nodes' refusals are in their logs; the console names every one of them."""
    result = subprocess.run(
        [*UNPRIVILEGED, str(BIN / 'experiment'), '--runs-dir', str(tmp_path), '--no-report',
         '--quiet', '--set', 'time_mode=real_time', '--set', 'path.hold_duration=0.0'],
        capture_output=True, text=True, timeout=180, env=without_domain_id())
    refused = {line.split(':')[2].strip() for line in result.stderr.splitlines()
               if line.startswith('experiment: warning:') and 'scheduling refused' in line}
    assert refused == {'plant', 'controller', 'trajectory', 'recorder'}, result.stderr


def test_a_priority_as_high_as_the_kernels_threads_is_a_caution_naming_the_parameter():
    def outcome(policy, priority):
        return realtime.SchedulingOutcome(policy=policy, priority=priority, cpus=(0,),
                                          memory_locked=True)
    assert 'scheduling.priority' in outcome('fifo', realtime.KERNEL_THREAD_PRIORITY).caution()
    assert outcome('rr', 99).caution()
    assert not outcome('fifo', 98).caution() and not outcome('other', 0).caution()


@needs_setpriv
def test_a_refused_request_with_required_is_an_error_with_exit_code_2(tmp_path):
    proc, log, _ = _start_plant(tmp_path, UNPRIVILEGED, **{'scheduling.required': True})
    assert proc.wait(timeout=60) == 2
    lines = log.read_text().strip().splitlines()
    assert len(lines) == 1 and 'scheduling refused' in lines[0]


@needs_fifo
def test_the_scheduling_a_node_reports_is_what_the_kernel_has(tmp_path):
    import rclpy

    from scara_smc.experiment.graph_calls import ObserverRunner, wait_until
    from scara_smc.experiment.observer import ExperimentObserver
    cpu = realtime.available_cpus()[-1]
    proc, log, graph = _start_plant(tmp_path, **{'scheduling.priority': 33,
                                          'scheduling.cpus': str(cpu)})
    rclpy.init()
    observer = ExperimentObserver([])
    runner = ObserverRunner([observer])
    try:
        wait_until(lambda: observer.latest_status('plant: scheduling') is not None, 30.0,
                   lambda: 'no scheduling status: ' + log.read_text(),
                   alive=lambda: proc.poll() is None or pytest.fail(log.read_text()))
        reported = observer.latest_status('plant: scheduling')
        kernel = realtime.current_scheduling(proc.pid)
        assert (kernel.policy, kernel.priority, kernel.cpus) == ('fifo', 33, (cpu,))
        assert reported['policy'] == kernel.policy
        assert int(reported['priority']) == kernel.priority
        assert realtime.parse_cpu_list(reported['cpus']) == kernel.cpus
        assert reported['memory_locked'] == str(kernel.memory_locked) == 'True'
        # the DDS threads, created after the request, inherited it
        threads = {int(t): Path(f'/proc/{proc.pid}/task/{t}/comm').read_text().strip()
                   for t in os.listdir(f'/proc/{proc.pid}/task')}
        other = {name for t, name in threads.items()
                 if os.sched_getscheduler(t) != os.SCHED_FIFO}
        assert not other, f'threads without the request: {other}'
        # the loop's thread on its CPU; the library's threads (Fast DDS's, built before the
        # request) on every CPU the process was started with
        assert os.sched_getaffinity(proc.pid) == {cpu}
        allowed = set(realtime.available_cpus())
        pinned = {name for t, name in threads.items() if t != proc.pid
                  and name.startswith('dds.') and os.sched_getaffinity(t) != allowed}
        assert not pinned and any(n.startswith('dds.') for n in threads.values()), pinned
    finally:
        runner.stop()
        observer.destroy_node()
        rclpy.try_shutdown()
        assert graph.stop(timeout=20) == {'plant': 0}


@needs_fifo
def test_a_real_time_plant_never_takes_a_whole_core(tmp_path):
    """With a guard band of half a period (0.5 ms spun in front of every deadline) and the
    loop running, the plant's CPU time stays well below the one core it is pinned to."""
    import rclpy

    from scara_smc.experiment.observer import ExperimentObserver, start_experiment
    from scara_smc.nodes.streams import experiment_streams
    params = parameter_file(tmp_path / 'p.yaml', {'time_mode': 'real_time',
                                                  'diagnostics_period': 0.2,
                                                  'path.hold_duration': 30.0},
                            plant={'autostart': False, 'deadline_spin_margin': 0.0005})
    rclpy.init()
    observer = ExperimentObserver(experiment_streams('joint_state', lock_step=False))
    runner = real_time_observer_runner(observer)
    graph = GraphProcesses(['plant', 'trajectory', 'controller'], params, tmp_path)
    plant = graph.procs['plant']
    try:
        start_experiment(observer, 30.0, 0.2, alive=graph.check_alive)
        if runaway := commands_or_runaway(observer, 100, 30.0):  # a host too slow for 1 ms
            assert 'demoted to SCHED_OTHER' in runaway
            # the demoted process is the one the report names (the plant, or another node
            # of the graph whose work no longer fits): none of its threads is real-time
            demoted = int(re.search(r'of process (\d+)', runaway).group(1))
            assert demoted in {proc.pid for proc in graph.procs.values()}, runaway
            time.sleep(0.5)
            assert not any(t.real_time for t in ProcessThreads(demoted).sample())
            return
        threads = ProcessThreads(plant.pid)

        def real_time_cpu_seconds():  # of the threads that are real-time now
            return sum(t.cpu_ns for t in threads.sample() if t.real_time) * 1e-9

        def published():
            return int(observer.latest_status('plant: loop')['published'])

        states, before, started = published(), real_time_cpu_seconds(), time.monotonic()
        time.sleep(3.0)
        share = (real_time_cpu_seconds() - before) / (time.monotonic() - started)
        time.sleep(0.5)  # the next diagnostics
        if not runaway_text(observer):  # else demoted meanwhile (a slow host)
            # it ran its periods meanwhile
            assert published() - states > 1000, (
                f"the plant's loop status: {observer.latest_status('plant: loop')} "
                f"(published {states} 3.5 s before); its log ends: {graph.log('plant')[-3000:]}")
        # a library thread that spins (Fast DDS) is demoted by the watchdog within a window:
        # what stays real-time never holds a core. A loop that spins through its periods
        # holds 0.99-1.0 of its core; this one blocks in every period, however little is left
        # beside the half period's guard band and the work (0.6-0.92 here, loaded).
        assert share < 0.97, f'the real-time threads of the plant took {share:.0%} of a core'
    finally:
        graph.stop()
        runner.stop()
        observer.destroy_node()
        rclpy.try_shutdown()


def test_a_loop_whose_work_leaves_no_time_to_wait_still_answers_its_services():
    """A node whose every period overruns (no period leaves time to sleep before the next
    deadline: a host too slow for the period) still has its services answered: the spin
    loop gives the executor its turn after each such period."""
    import rclpy
    from rclpy.node import Node

    from scara_smc.experiment.graph_calls import ObserverRunner, node_parameters
    loop = subprocess.Popen([sys.executable, str(HELPERS / 'overrunning_loop.py'), '60'],
                            stdout=subprocess.PIPE, text=True)
    rclpy.init()
    caller = Node('overrun_caller')
    runner = ObserverRunner([caller])
    try:
        assert loop.stdout.readline().strip() == 'ready'
        def still_running():
            assert loop.poll() is None, f'the loop exited ({loop.returncode})'
        answer = answered(
            lambda _: node_parameters(caller, '/overrunning_loop', ['period_ns'], 5.0), 6,
            'a parameter of the overrunning loop', still_running)
        assert answer == {'period_ns': 1_000_000}, 'no answer while the loop overran'
        assert loop.poll() is None  # answered while overrunning, not after the loop ended
    finally:
        loop.kill()
        loop.wait()
        runner.stop()
        caller.destroy_node()
        rclpy.try_shutdown()
