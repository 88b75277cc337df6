"""The runaway watchdog, for real: real-time threads that spin are demoted, a normal-priority
probe gets the CPU back, an overloaded plant fails the run naming its process, and nothing
real-time is left running."""
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from graph_support import BIN

from scara_smc.nodes.ros_env import without_domain_id
from scara_smc.rt.process_threads import ProcessThreads, ThreadSample
from scara_smc.rt.runaway import RunawayBudget
from scara_smc.rt.thread_meters import RealTimeMeter

try:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    CAN_SET_FIFO = True
except PermissionError:
    CAN_SET_FIFO = False
needs_fifo = pytest.mark.skipif(not CAN_SET_FIFO, reason='no CAP_SYS_NICE or rtprio limit')

# helper programs, each a process of its own
HELPERS = Path(__file__).resolve().parent / 'helpers'



def probe_worst(probe) -> float:
    """The longest wait a probe reported (it is ended first)."""
    probe.terminate()
    lines = probe.communicate(timeout=30)[0].split()
    return max((float(x) for x in lines if x != 'ready'), default=float('inf'))



def test_the_meter_sums_real_time_threads_over_a_whole_window_only():
    meter = RealTimeMeter(window_ns=200_000_000)
    first = [ThreadSample(1, True, 0), ThreadSample(2, True, 0), ThreadSample(3, False, 0)]
    assert meter.add(0, first) == (0.0, {})  # no window covered yet
    share, per_thread = meter.add(100_000_000, [ThreadSample(1, True, 90_000_000),
                                                ThreadSample(2, True, 0),
                                                ThreadSample(3, False, 100_000_000)])
    assert share == 0.0  # still half a window
    share, per_thread = meter.add(200_000_000, [ThreadSample(1, True, 180_000_000),
                                                ThreadSample(2, True, 20_000_000),
                                                ThreadSample(3, False, 200_000_000)])
    assert share == pytest.approx(1.0)  # 0.9 + 0.1; the normal thread does not count
    assert per_thread == {1: pytest.approx(0.9), 2: pytest.approx(0.1)}


@needs_fifo
def test_threads_are_listed_again_every_few_looks_and_a_new_real_time_thread_is_seen():
    """Between refreshes a look only re-reads the known threads' CPU time; a thread that
    starts, turns real-time or ends is seen at the next refresh, and at once on request."""
    child = subprocess.Popen(
        [sys.executable, '-c', 'import sys, threading, time\n'
         'def spin():\n    end = time.monotonic() + 60\n'
         '    while time.monotonic() < end and not sys.stdin.closed: time.sleep(0.001)\n'
         'sys.stdin.readline(); threading.Thread(target=spin, daemon=True).start()\n'
         'print("started", flush=True); sys.stdin.readline()'],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    threads = ProcessThreads(child.pid, refresh_every=3)
    try:
        assert [t.real_time for t in threads.sample()] == [False]
        child.stdin.write('\n')
        child.stdin.flush()
        assert child.stdout.readline().strip() == 'started'
        second = max(int(t) for t in os.listdir(f'/proc/{child.pid}/task'))
        os.sched_setscheduler(second, os.SCHED_FIFO, os.sched_param(1))
        seen = [len(threads.sample()) for _ in range(3)]  # looks 2-4: look 4 refreshes
        assert seen == [1, 1, 2]
        assert {t.tid: t.real_time for t in threads.sample()}[second] is True
        os.sched_setscheduler(second, os.SCHED_OTHER, os.sched_param(0))
        assert not any(t.real_time for t in threads.sample(refresh=True))
        cpu = {t.tid: t.cpu_ns for t in threads.sample()}
        assert cpu[child.pid] > 0 and set(cpu) == {child.pid, second}
    finally:
        threads.close()
        child.kill()
        child.wait()


def test_a_budget_that_cannot_hold_is_refused():
    with pytest.raises(ValueError, match='check_period_s'):
        RunawayBudget(0.9, window_s=0.1, check_period_s=0.2)
    with pytest.raises(ValueError, match='share'):
        RunawayBudget(0.0)
    with pytest.raises(ValueError, match='startup_window_s'):
        RunawayBudget(0.9, window_s=1.0, check_period_s=0.1, startup_window_s=0.5)


@needs_fifo
def test_a_spinning_real_time_thread_is_demoted_and_a_normal_process_runs_again():
    cpu = sorted(os.sched_getaffinity(0))[-1]
    window = 0.1
    spinner = subprocess.Popen([sys.executable, str(HELPERS / 'spinner.py'), str(cpu), '3.0',
                                str(window)],
                               stdout=subprocess.PIPE, text=True)
    probe = subprocess.Popen([sys.executable, str(HELPERS / 'probe.py'), str(cpu), '2.5'],
                             stdout=subprocess.PIPE, text=True)
    try:
        out, _ = spinner.communicate(timeout=30)
        worst = probe_worst(probe)
    finally:
        for proc in (spinner, probe):
            if proc.poll() is None:
                proc.kill()
    result = json.loads(out)
    assert result['policy'] == os.SCHED_OTHER
    report = result['report']
    # over its budget; on a slow host (its share of wall time lower) it never blocks
    assert report['process'] == 'spinner' and report['causes'], report
    # each cause the report gives is borne out by its figures
    assert ('unblocked' in report['causes']) == bool(report['unblocked'])
    assert any(name.startswith('python') for name in report['demoted'])
    # without the watchdog the probe would wait for the whole 3 s spin (less RT throttling)
    assert worst < window + 0.4, f'the probe waited {worst:.3f} s'


@needs_fifo
def test_an_overloaded_real_time_plant_is_demoted_and_fails_the_run_naming_it(tmp_path):
    """400 RK4 sub-steps a period: the plant's loop thread can never block, the watchdog
    demotes its process, the plant goes to safe torque off and experiment exits 1 naming
    the plant; a normal-priority probe on the plant's CPU runs meanwhile."""
    cpu = sorted(os.sched_getaffinity(0))[-1]
    probe = subprocess.Popen([sys.executable, str(HELPERS / 'probe.py'), str(cpu), '40'],
                             stdout=subprocess.PIPE, text=True)
    assert probe.stdout.readline().strip() == 'ready'
    try:
        proc = subprocess.run(
            [str(BIN / 'experiment'), '--runs-dir', str(tmp_path), '--name', 'overload',
             '--no-report', '--quiet', '--set', 'time_mode=real_time',
             '--set', 'plant:integration_substeps=400',
             '--set', 'scheduling.runaway_window=0.1',
             '--set', 'path.hold_duration=5.0', '--timeout', '60'],
            capture_output=True, text=True, timeout=180, env=without_domain_id())
    finally:
        worst = probe_worst(probe)
    assert proc.returncode == 1, proc.stderr
    # on a host too slow for the whole graph the controller may be the first one demoted
    named = [line for line in proc.stderr.splitlines()
             if re.match(r'experiment: (plant|controller|trajectory): runaway', line)]
    assert len(named) == 1 and 'demoted to SCHED_OTHER' in named[0], proc.stderr
    run = json.loads((tmp_path / 'overload' / 'run.json').read_text())
    # run.json holds every process's report (both may have been demoted): the named one too
    assert any(named[0].removeprefix('experiment: ').startswith(report.split(':')[0])
               for report in run['runaway']), run['runaway']
    plant = list((tmp_path / 'overload').glob('runaway-plant-*.json'))
    if named[0].startswith('experiment: plant'):
        report = json.loads(plant[0].read_text())
        # over budget, never blocking or starving others: whichever the window saw first
        assert report['causes'] and report['window_s'] == 0.1, report
        assert ('unblocked' in report['causes']) == bool(report['unblocked'])
        assert any(name.startswith('plant[') for name in report['demoted'])
    # the spin lasts a window and a look: then the machine is everyone's again
    assert worst < 1.0, f'a normal process waited {worst:.3f} s during the run'




def already_slowed() -> bool:
    """True when this session runs under a slow-host emulation already (its spinners)."""
    for entry in Path('/proc').iterdir():
        try:
            command = (entry / 'cmdline').read_bytes() if entry.name.isdigit() else b''
        except OSError:
            continue
        if b'slow' in command and b'host' in command:
            return True
    return False


@needs_fifo
def test_real_time_threads_that_starve_normal_processes_are_demoted_below_their_budget():
    if already_slowed():
        pytest.skip('needs its own slow-host emulation')
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / 'bench'))
    from slow_host import SlowHost
    with SlowHost(6.0, max_s=20.0):
        out = subprocess.run([sys.executable, str(HELPERS / 'starving.py'), '4.0'],
                             capture_output=True,
                             text=True, timeout=60).stdout
    report = json.loads(out)
    assert report is not None, 'the watchdog did not fire'
    assert report['causes'] == ['starved'] and not report['unblocked']
    assert report['normal_starved_s'] > 0.25
    assert report['demoted']
