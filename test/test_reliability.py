"""Failing safe: bad parameters named, no child outliving a killed experiment, loopback only."""
import os
import re
import shutil
import signal
import subprocess
import time

import numpy as np
import pytest
from graph_support import (
    BIN,
    GraphProcesses,
    alive,
    commands_or_runaway,
    descendants_of,
    node_processes,
    parameter_file,
    real_time_observer_runner,
    runaway_text,
)

from scara_smc.experiment.graph_calls import wait_until
from scara_smc.nodes.ros_env import without_domain_id
from scara_smc.params import errors, parameters
from scara_smc.records import bag_analysis, bag_reading
from scara_smc.rt import process_requests

ENV = without_domain_id()

# (override, parameter named in the error). Checked through the same definitions and
# builders every node uses at start.
BAD = [
    ({'period': 0.0}, 'period'), ({'period': -0.001}, 'period'), ({'period': 'fast'}, 'period'),
    ({'period': 1}, 'period'), ({'period': float('nan')}, 'period'),
    ({'period': 0.0007}, 'period'),
    ({'time_mode': 'turbo'}, 'time_mode'), ({'command_interface': 'twist'}, 'command_interface'),
    ({'joint_names': ['base_joint']}, 'joint_names'),
    ({'joint_names': ['a', 'b', 'c']}, 'joint_names'), ({'joint_names': 'base'}, 'joint_names'),
    ({'arm.p1': -3.0}, 'arm.p1'), ({'arm.p2': 0.0}, 'arm.p2'), ({'arm.p1': 0.2}, 'arm.p1'),
    ({'arm.link1_length': 0.0}, 'arm.link1_length'),
    ({'arm.link2_length': float('inf')}, 'arm.link2_length'),
    ({'coulomb_friction': [-1.0, 1.0]}, 'coulomb_friction'),
    ({'coulomb_friction': [1.0, 'x']}, 'coulomb_friction'),
    ({'torque_limits': [0.0, 39.2]}, 'torque_limits'),
    ({'torque_limits': [245.0]}, 'torque_limits'),
    ({'encoder_counts_per_revolution': 0}, 'encoder_counts_per_revolution'),
    ({'encoder_counts_per_revolution': -153600}, 'encoder_counts_per_revolution'),
    ({'encoder_counts_per_revolution': 1.5}, 'encoder_counts_per_revolution'),
    ({'integration_substeps': 0}, 'integration_substeps'),
    ({'elbow_sign': 0}, 'elbow_sign'), ({'initial_pose': 'anywhere'}, 'initial_pose'),
    ({'path.end': [0.7, 0.0]}, 'path.end'), ({'path.start': [0.0, 0.05]}, 'path.start'),
    ({'path.end': [0.3, -0.3]}, 'path.end'),  # through the folded singularity near the base
    ({'path.end': [-0.3, 0.3]}, 'path.end'),  # zero length
    ({'path.ramp_up_duration': 0.0}, 'path.ramp_up_duration'),
    ({'path.cruise_duration': -1.0}, 'path.cruise_duration'),
    ({'path.workspace_margin': -0.01}, 'path.workspace_margin'),
    ({'control_law': 'pid'}, 'control_law'),
    ({'chattering_free_smc.sliding_slope': [100.0, -80.0]}, 'chattering_free_smc.sliding_slope'),
    ({'chattering_free_smc.lyapunov_rate': [0.0, 15.0]}, 'chattering_free_smc.lyapunov_rate'),
    ({'chattering_free_smc.update_gain': [0.05]}, 'chattering_free_smc.update_gain'),
    ({'chattering_free_smc.force_limit': [150.0, 0.0]}, 'chattering_free_smc.force_limit'),
    ({'sign_smc.switching_gain': [-1.0, 1.0]}, 'sign_smc.switching_gain'),
    ({'boundary_layer_smc.boundary_layer': [0.0, 0.05]}, 'boundary_layer_smc.boundary_layer'),
    ({'computed_torque.model_inertia_scale': 0.0}, 'computed_torque.model_inertia_scale'),
    ({'nominal_configuration': [0.0, 0.0]}, 'nominal_configuration'),
    ({'payload_mass': -1.0}, 'payload_mass'), ({'friction_scale': -0.5}, 'friction_scale'),
    ({'measurement_delay_samples': -1}, 'measurement_delay_samples'),
    ({'tip_disturbance_profile': 'square'}, 'tip_disturbance_profile'),
    ({'lock_step_timeout': 0.0}, 'lock_step_timeout'),
    ({'lookahead_samples': 0}, 'lookahead_samples'),
    ({'clock_period_samples': 0}, 'clock_period_samples'),
    ({'clock_period_samples': 100}, 'lookahead_samples'),  # setpoints would stop short
    ({'evaluation_period_samples.lock_step': 0}, 'evaluation_period_samples.lock_step'),
    ({'evaluation_period_samples.real_time': 1001}, 'evaluation_period_samples.real_time'),
]


def test_there_are_at_least_thirty_distinct_bad_cases():
    assert len({repr(sorted(o.items())) for o, _ in BAD}) == len(BAD) >= 30


@pytest.mark.parametrize('override, name', BAD, ids=[f'{n}={list(o.values())[0]!r}'
                                                     for o, n in BAD])
def test_bad_parameter_is_refused_in_one_line_naming_it(override, name):
    with pytest.raises(errors.ParameterError) as error:
        process_requests.check_graph(parameters.graph_values(overrides=override))
    message = str(error.value)
    assert '\n' not in message
    assert f"parameter '{name}'" in message
    value = list(override.values())[0]
    shown = value if not isinstance(value, list) else value[0]
    assert str(shown).split('.')[0] in message or repr(shown) in message


def test_a_killed_experiment_leaves_no_node_behind_and_its_bag_is_recovered(tmp_path):
    proc = subprocess.Popen([str(BIN / 'experiment'), '--runs-dir', str(tmp_path), '--name',
                             'kill9', '--quiet', '--set', 'path.hold_duration=30.0'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=ENV)
    bag_file = tmp_path / 'kill9' / 'bag' / 'bag.mcap'
    nodes = []
    deadline = time.monotonic() + 90
    # running, with at least two whole chunks (1 MiB each) written
    while len(nodes) < 3 or not bag_file.is_file() or bag_file.stat().st_size < 2.2 * 2 ** 20:
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < deadline
        nodes = list(node_processes(proc.pid).values())
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 15
    while any(alive(pid) for pid in nodes):
        assert time.monotonic() < deadline, 'a node outlived the killed experiment'
        time.sleep(0.1)

    bag = bag_file.parent
    assert not (bag / 'metadata.yaml').exists()
    done = subprocess.run([str(BIN / 'bag_recover'), str(bag)], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    recovered = bag.with_name('bag_recovered')
    record = bag_analysis.read_record(recovered)  # the standard reader opens it
    assert len(record.t) >= 1000  # two chunks hold about 1.8 s of the experiment
    # Nothing lost before the cut: every per-period topic holds samples 0, 1, 2, ... without
    # a gap. (Topics stop at different samples: the recorder takes each writer's messages
    # in its own order, so a chunk boundary cuts them at different places.)
    topics, run_parameters = bag_reading.read_messages(recovered)
    for topic, messages in topics.items():
        if topic in ('/diagnostics', '/robot_description', '/plant/markers',
                     '/trajectory/markers', '/trajectory/path_markers'):  # not per period
            continue
        stamps = [(t.sec * 1_000_000_000 + t.nanosec) for t in (
            m.clock if topic == '/clock' else m.header.stamp for m in messages)]
        assert len(stamps) >= 1000 and stamps == [k * 1_000_000 for k in range(len(stamps))], \
            topic
    # the cut may leave the last joint states without their setpoints (the recorder took
    # the trajectory's messages later than the plant's): the reference is there up to those
    last_setpoint = max(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
                        for m in topics['/setpoint/pose'])
    covered = record.t <= last_setpoint + 1e-9
    assert covered.sum() >= 1000 and np.isfinite(record.x_desired[covered]).all()
    assert run_parameters is not None  # the run's parameters.yaml went into the bag
    assert run_parameters['plant']['path.hold_duration'] == 30.0
    again = subprocess.run([str(BIN / 'bag_recover'), str(recovered)], capture_output=True,
                           text=True, timeout=60)
    assert again.returncode == 2 and 'nothing to recover' in again.stderr


# A network namespace of the test's own, as ../shared/tools/sealed-net builds it: loopback
# plus an uplink (one end of a veth pair, with an address and the default route) that leads
# nowhere. The packets the command sends on that uplink are counted inside the namespace, so
# no other process of the host (or of the namespace the suite runs in) adds to them.
_UPLINK_SCRIPT = r"""
set -e
ip link set lo up
ip link add up0 type veth peer name up1
for i in up0 up1; do echo 1 > /proc/sys/net/ipv6/conf/$i/disable_ipv6; done
ip link set up0 multicast on up
ip link set up1 up
ip addr add 10.199.0.2/24 dev up0
ip route add default dev up0
txp() { awk -F'[: ]+' '$2 == "up0" {print $11}' /proc/net/dev; }
before=$(txp)
set +e
"$@"
rc=$?
after=$(txp)
echo "uplink_tx_packets=$((after - before))" >&2
exit $rc
"""


def _in_sealed_namespace(command: list[str], env: dict[str, str]
                         ) -> tuple[subprocess.CompletedProcess, int]:
    """Run ``command`` in a network namespace of its own (unshare -n) with a dead-end uplink;
    its result and the packets it sent on the uplink."""
    if shutil.which('unshare') is None or shutil.which('ip') is None:
        pytest.skip('unshare and ip (util-linux, iproute2) are needed for a namespace')
    probe = subprocess.run(['unshare', '-n', 'true'], capture_output=True)
    if probe.returncode != 0:
        pytest.skip(f'no network namespace here: {probe.stderr.decode().strip()}')
    proc = subprocess.run(['unshare', '-n', 'bash', '-c', _UPLINK_SCRIPT, 'sealed', *command],
                          capture_output=True, text=True, timeout=300, env=env)
    found = re.findall(r'^uplink_tx_packets=(-?\d+)$', proc.stderr, re.MULTILINE)
    assert found, proc.stderr[-2000:]
    return proc, int(found[-1])


def test_a_full_experiment_sends_nothing_off_loopback(tmp_path):
    # nothing set: the experiment chooses localhost-only discovery by itself
    env = {k: v for k, v in ENV.items() if k != 'ROS_AUTOMATIC_DISCOVERY_RANGE'}
    proc, sent = _in_sealed_namespace(
        [str(BIN / 'experiment'), '--runs-dir', str(tmp_path), '--name', 'loop', '--quiet',
         '--no-report'], env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert sent == 0, proc.stderr[-3000:]


def test_the_uplink_count_sees_an_experiment_that_sends_off_loopback(tmp_path):
    # the same count, with discovery on the subnet: the experiment keeps a range it is given,
    # and its participants announce themselves on the uplink
    env = {**ENV, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}
    proc, sent = _in_sealed_namespace(
        [str(BIN / 'experiment'), '--runs-dir', str(tmp_path), '--name', 'subnet', '--quiet',
         '--no-report', '--set', 'path.hold_duration=0.0'], env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert sent > 0


def test_watchdogs_torque_off_on_a_killed_controller_and_recover(tmp_path):
    import rclpy

    from scara_smc.experiment.observer import ExperimentObserver, start_experiment
    from scara_smc.nodes.streams import experiment_streams

    # a timeout of 50 periods: on this shared machine commands are now and then a few
    # periods late, and the test is about a controller that is gone, not a late one
    params = parameter_file(tmp_path / 'p.yaml', {'time_mode': 'real_time',
                                                  'diagnostics_period': 0.1,
                                                  'path.hold_duration': 30.0},
                            plant={'autostart': False, 'command_timeout_periods': 50},
                            controller={'state_timeout_periods': 50})
    rclpy.init()
    observer = ExperimentObserver(experiment_streams('joint_state', lock_step=False))
    runner = real_time_observer_runner(observer)
    graph = GraphProcesses(['plant', 'trajectory', 'controller'], params, tmp_path)

    def status(node):
        return (observer.latest_status(f'{node}: loop') or {}).get('_message')

    try:
        start_experiment(observer, 30.0, 0.2, alive=graph.check_alive)
        if runaway := commands_or_runaway(observer, 200, 30.0):  # a host too slow for 1 ms
            assert 'demoted to SCHED_OTHER' in runaway
            return
        os.kill(graph.procs['controller'].pid, signal.SIGKILL)
        graph.procs['controller'].wait()
        # the kill may also make a plant thread spin (ros2/rmw_fastrtps#666) or starve the
        # host's normal processes: then its watchdog demotes it, in safe torque off as well
        wait_until(lambda: status('plant') == 'safe torque off: no commands'
                   or (status('plant') or '').startswith('runaway'), 20.0,
                   lambda: f'plant says {status("plant")!r}')
        stats = observer.latest_status('plant: loop')
        if status('plant').startswith('runaway'):
            assert stats['torque_off'] == 'True', stats
            assert 'demoted to SCHED_OTHER' in stats['_message'], stats
            return
        assert stats['torque_off'] == 'True' and int(stats['torque_off_periods']) > 0
        commands_before = observer.count('joint_commands')
        (tmp_path / 'again').mkdir()
        restarted = GraphProcesses(['controller'], params, tmp_path / 'again')
        graph.procs['controller'] = restarted.procs['controller']
        # Fast DDS may spin a writer's thread of the plant after its reader was killed
        # (ros2/rmw_fastrtps#666), and a loaded host may not give the restarted controller
        # its 1 ms: then a watchdog demotes that process and the plant stays in safe torque
        # off for the rest of the run, saying so; else commands bring torque back
        wait_until(lambda: bool(runaway_text(observer))
                   or (status('plant') == 'running'
                       and observer.count('joint_commands') > commands_before + 200), 30.0,
                   lambda: (f'plant says {status("plant")!r}, restarted controller says '
                            f'{status("controller")!r}; its log: '
                            f'{restarted.log("controller")[-1500:]}'),
                   alive=graph.check_alive)
        if status('plant').startswith('runaway'):
            stats = observer.latest_status('plant: loop')
            assert stats['torque_off'] == 'True' and int(stats['runaway_events']) == 1
            assert 'demoted to SCHED_OTHER' in graph.log('plant')
            return  # the restarted controller need not have answered a state since
        if runaway := runaway_text(observer):  # the restarted controller was demoted
            assert 'demoted to SCHED_OTHER' in runaway
            return
        os.kill(graph.procs['plant'].pid, signal.SIGKILL)
        graph.procs['plant'].wait()
        # the kill may make a controller thread spin as well: then its watchdog demotes it
        wait_until(lambda: status('controller') == 'input stale: no joint states'
                   or (status('controller') or '').startswith('runaway'), 20.0,
                   lambda: f'controller says {status("controller")!r}')
        if status('controller').startswith('runaway'):
            assert 'demoted to SCHED_OTHER' in status('controller')
    finally:
        for proc in graph.procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        runner.stop()
        observer.destroy_node()
        rclpy.try_shutdown()


@pytest.fixture
def small_disk(tmp_path):
    """A folder on a 4 MiB file system (tmpfs), or None where mounting is not allowed."""
    folder = tmp_path / 'small'
    folder.mkdir()
    mounted = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=4m', 'tmpfs', str(folder)],
                             capture_output=True).returncode == 0
    yield folder if mounted else None
    if mounted:
        subprocess.run(['umount', '-l', str(folder)], check=False)


def test_a_full_disk_fails_the_experiment_at_once_and_keeps_the_bag_recoverable(
        tmp_path, small_disk):
    import resource
    limit = None
    if small_disk is None:  # a file-size limit stands in: writes past it fail with EFBIG
        limit = 1536 * 1024
    runs = small_disk if small_disk is not None else tmp_path / 'runs'

    def limit_files():
        if limit is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    started = time.monotonic()
    proc = subprocess.Popen([str(BIN / 'experiment'), '--runs-dir', str(runs), '--name', 'full',
                             '--quiet', '--no-report'], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=ENV, preexec_fn=limit_files)
    if small_disk is not None:  # the bag fits when the run starts; then the disk fills up
        bag = runs / 'full' / 'bag'
        deadline = time.monotonic() + 60
        while not any(bag.glob('*.mcap')) and time.monotonic() < deadline:
            time.sleep(0.05)
        free = __import__('shutil').disk_usage(small_disk).free
        (small_disk / 'filler').write_bytes(b'\0' * (free - (1280 << 10)))  # 1 chunk
    _, stderr = proc.communicate(timeout=120)
    elapsed = time.monotonic() - started
    # every node's log, for a failure's message (the small disk is unmounted after the test)
    logs = ''.join(f'\n--- {log.name}:\n{log.read_text(errors="replace")[-3000:]}'
                   for log in sorted((runs / 'full' / 'logs').glob('*.log')))
    assert proc.returncode == 1, stderr + logs
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and 'recording failed' in lines[0], stderr + logs
    assert ('No space left on device' in lines[0] or 'File too large' in lines[0])
    assert 'Traceback' not in stderr and elapsed < 60  # not --timeout (600 s)
    recovered = tmp_path / 'recovered'
    rec = subprocess.run([str(BIN / 'bag_recover'), str(runs / 'full' / 'bag'), '-o',
                          str(recovered)], capture_output=True, text=True, timeout=60)
    assert rec.returncode == 0, rec.stdout + rec.stderr
    from rosbags.highlevel import AnyReader
    with AnyReader([recovered]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts.get('/joint_states', 0) > 100, counts


def test_a_run_that_cannot_fit_or_finish_is_refused_before_it_starts(tmp_path, small_disk):
    cases = [(['--set', 'time_mode=real_time', '--timeout', '2', '--runs-dir',
               str(tmp_path)], 'longer than --timeout 2 s')]
    if small_disk is not None:
        cases.append((['--set', 'path.hold_duration=30.0', '--runs-dir', str(small_disk)],
                       'GB free in'))
    for arguments, reason in cases:
        started = time.monotonic()
        proc = subprocess.run([str(BIN / 'experiment'), *arguments], capture_output=True,
                              text=True, timeout=60, env=ENV)
        lines = [line for line in proc.stderr.splitlines() if line.strip()]
        assert proc.returncode == 2 and len(lines) == 1 and reason in lines[0], proc.stderr
        assert 'a bag of about' in lines[0] and time.monotonic() - started < 20


def _time_to_entry(executable: str) -> float:
    """s until ``executable`` has reached the package's entry point (scara_smc.entry): before
    that the interpreter and the console script run (Python's own SIGINT handling)."""
    from scara_smc.entry import PROBE_ENV
    started = time.monotonic()
    subprocess.run([str(BIN / executable)], check=True, env=dict(os.environ, **{PROBE_ENV: '1'}))
    return time.monotonic() - started


def _skip_before_the_entry(delay: float, executable: str) -> None:
    """Skip a delay that may come before the entry point: the start is measured once here,
    and the run that follows may take twice as long on a loaded host."""
    if delay < 2 * (start := _time_to_entry(executable)):
        pytest.skip(f'{executable} takes {start:.3f} s to reach its entry point on this host '
                    '(up to twice that under load)')


CTRL_C_DELAYS = [0.05, 0.2, 0.5, 1.0, 2.0]


@pytest.mark.parametrize('delay', CTRL_C_DELAYS)
def test_ctrl_c_at_any_time_of_the_start_is_one_line_and_leaves_nothing(tmp_path, delay):
    _skip_before_the_entry(delay, 'experiment')
    proc = subprocess.Popen([str(BIN / 'experiment'), '--runs-dir', str(tmp_path), '--name',
                             'r', '--no-report', '--quiet'], stderr=subprocess.PIPE, text=True,
                            env=ENV)
    time.sleep(delay)
    children = descendants_of(proc.pid)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert 'Traceback' not in err and 'interrupted' in err, err
    if 'bag closed' in err:
        assert (tmp_path / 'r' / 'bag' / 'metadata.yaml').is_file()
    time.sleep(0.5)
    assert not [pid for pid in children if alive(pid)]


@pytest.mark.parametrize('executable', ['plant', 'recorder'])
@pytest.mark.parametrize('delay', CTRL_C_DELAYS)
def test_ctrl_c_of_a_starting_node_or_recorder_is_at_most_one_line(tmp_path, executable,
                                                                   delay):
    """While importing it is one line and 130; once the handling is installed, the node or
    recorder stops in order (0): never a traceback, nothing left running."""
    _skip_before_the_entry(delay, executable)
    arguments = ['-o', str(tmp_path / 'bag')] if executable == 'recorder' else []
    proc = subprocess.Popen([str(BIN / executable), *arguments], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    time.sleep(delay)
    children = descendants_of(proc.pid)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert 'Traceback' not in err, err
    if proc.returncode == 130:
        assert err.strip() == f'{executable}: interrupted (SIGINT) while starting; nothing ' \
            'was started', err
    else:
        assert proc.returncode == 0, err
    time.sleep(0.5)
    assert not [pid for pid in children if alive(pid)]


@pytest.mark.parametrize('time_mode', ['real_time', 'lock_step'])
def test_a_run_that_falls_silent_is_stopped_naming_it_not_left_to_its_timeout(
        tmp_path, time_mode):
    """Every node stopped (SIGSTOP) while the loop runs: nothing reaches the recorder. The
    run fails within seconds (in lock-step: twice the plant's lock_step_timeout, which it
    could not act on), naming the streams on which nothing was received, instead of waiting
    for its --timeout; no node is left behind."""
    from scara_smc.experiment.run import LOCK_STEP_SILENCE_FACTOR, REAL_TIME_SILENCE_LIMIT
    from scara_smc.nodes.streams import experiment_streams
    lock_step_timeout = 3.0
    limit = (REAL_TIME_SILENCE_LIMIT if time_mode == 'real_time' else
             max(REAL_TIME_SILENCE_LIMIT, LOCK_STEP_SILENCE_FACTOR * lock_step_timeout))
    timeout = 20 * limit
    proc = subprocess.Popen([str(BIN / 'experiment'), '--runs-dir', str(tmp_path), '--name',
                             'r', '--no-report', '--timeout', str(timeout), '--set',
                             f'time_mode={time_mode}', '--set', 'path.hold_duration=60.0',
                             '--set', f'lock_step_timeout={lock_step_timeout}'],
                            stderr=subprocess.PIPE, text=True, env=ENV)
    nodes = []
    try:
        lines = []
        for line in proc.stderr:
            lines.append(line)
            if line.startswith('experiment: started'):
                break
        assert proc.poll() is None, ''.join(lines)
        time.sleep(0.5)  # the loop runs
        # (a process's /proc entry can lag on a loaded host: looked at until all three show)
        wait_until(lambda: len(node_processes(proc.pid)) == 3, 30.0,
                   lambda: f'not every node found: {node_processes(proc.pid)}')
        nodes = list(node_processes(proc.pid).values())
        for pid in nodes:
            os.kill(pid, signal.SIGSTOP)
        stopped = time.monotonic()
        rest = proc.stderr.read()
        proc.wait(timeout=timeout / 2)
        took = time.monotonic() - stopped
    finally:
        for pid in nodes:
            try:
                os.kill(pid, signal.SIGCONT)
            except ProcessLookupError:
                pass
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 1, rest
    assert took < timeout / 2
    if 'runaway: ' in rest and 'nothing received on ' not in rest:
        # a host too loaded for real time (other real-time work on it): the watchdog stopped
        # the run first, naming the node, before the silence's limit was reached
        assert 'the run is stopped' in rest, rest
        return
    # the streams first silent for the limit (those of the node stopped first, or whose
    # backlog this process took first)
    mode = 'a real-time run' if time_mode == 'real_time' else 'a lock-step run'
    silent = rest.split('nothing received on ', 1)[-1].split(f' for {limit:g} s of {mode}', 1)
    assert len(silent) == 2, rest
    assert set(silent[0].split(', ')) <= {s.topic for s in experiment_streams(
        'joint_state', lock_step=time_mode == 'lock_step') if s.per_period}, rest
    assert took < timeout / 2
    assert not [pid for pid in nodes if alive(pid)]


class _Counts:
    def __init__(self, topics):
        self.counts = dict.fromkeys(topics, 0)

    def count(self, topic):
        return self.counts[topic]


def test_silence_names_the_quiet_stream_and_restarts_after_this_process_was_stopped():
    from scara_smc.experiment.run import REAL_TIME_SILENCE_LIMIT, SILENCE_LOOK_GAP, Silence
    from scara_smc.nodes.streams import Stream
    observer = _Counts(['flowing', 'quiet', 'occasional'])
    streams = [Stream('flowing', object), Stream('quiet', object),
               Stream('occasional', object, per_period=False)]
    silence, now, look = Silence(observer, streams, 0.0), 0.0, SILENCE_LOOK_GAP / 20
    while not (silent := silence.silent(now)) and now < 2 * REAL_TIME_SILENCE_LIMIT:
        now += look
        observer.counts['flowing'] += 1
    assert silent == ['quiet'] and REAL_TIME_SILENCE_LIMIT < now <= REAL_TIME_SILENCE_LIMIT + look
    # stopped longer than the limit: on resuming, the quiet stream gets the whole limit again
    silence = Silence(observer, streams, 0.0)
    assert silence.silent(0.0) == []  # the counts so far, seen
    resumed = REAL_TIME_SILENCE_LIMIT + 2 * SILENCE_LOOK_GAP
    assert silence.silent(resumed) == []
    now = resumed
    while not (silent := silence.silent(now)) and now < resumed + 2 * REAL_TIME_SILENCE_LIMIT:
        now += look
    assert silent == ['flowing', 'quiet'] and now > resumed + REAL_TIME_SILENCE_LIMIT
