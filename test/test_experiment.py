"""The orchestrated experiment: exact bags, readable by two libraries, metrics, figures,
failures reported, no process left behind."""
import dataclasses
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from graph_support import BIN, alive, descendants_of, node_processes
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from scara_smc.core.arm import inverse_kinematics
from scara_smc.experiment import cli, plan, processes, recording
from scara_smc.experiment.run import Progress
from scara_smc.names import STACKS_SIGNAL
from scara_smc.nodes.ros_env import without_domain_id
from scara_smc.params import build, parameters
from scara_smc.params.node_parameters import typed
from scara_smc.records.bag_analysis import (
    assumed_parameters,
    read_record,
    record_parameters,
    task_forces,
)
from scara_smc.records.report import bag_loop_failures
from scara_smc.rt.loop_verdict import LoopCriteria, loop_failures
from scara_smc.sim.simulate import experiment_metrics, simulate

# Each experiment claims a ROS domain of its own (as it does for users who set none).
ENV = without_domain_id()
PER_PERIOD = ['/clock', '/joint_states', '/plant/true_joint_states', '/setpoint/pose',
              '/setpoint/twist', '/joint_commands', '/controller/force',
              '/controller/sliding_surface', '/controller/tracking_error']


@pytest.fixture(scope='module')
def default_run(tmp_path_factory):
    runs = tmp_path_factory.mktemp('runs')
    proc = subprocess.run([str(BIN / 'experiment'), '--runs-dir', str(runs), '--name', 'paper',
                           '--quiet'], capture_output=True, text=True, timeout=300, env=ENV)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return runs / 'paper', proc


def test_bag_holds_exactly_one_message_per_period_per_topic(default_run):
    run_dir, _ = default_run
    samples = len(simulate(parameters.graph_values()).t)
    with AnyReader([run_dir / 'bag']) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert all(c.digest.startswith('RIHS01_') for c in reader.connections)
    for topic in PER_PERIOD:
        assert counts[topic] == samples, (topic, counts)
    assert counts['/diagnostics'] >= 3  # each node reports at least once
    facts = json.loads((run_dir / 'run.json').read_text())
    # every node reported what it published, and the bag holds all of it
    assert {'/' + t: n for t, n in facts['published_counts'].items() if t != '/clock'} | {
        '/clock': facts['published_counts']['/clock']} == {t: samples for t in PER_PERIOD}
    assert facts['missing_messages'] == {}


def test_mcap_library_decodes_the_bag_from_its_own_definitions(default_run):
    run_dir, _ = default_run
    files = list((run_dir / 'bag').glob('*.mcap'))
    assert len(files) == 1
    counts = {}
    with open(files[0], 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, decoded in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == '/joint_states' and counts[channel.topic] == 1:
                assert list(decoded.name) == ['base_joint', 'elbow_joint']
    assert counts['/joint_commands'] == counts['/joint_states'] > 2000


def test_metrics_agree_with_simulate(default_run):
    run_dir, _ = default_run
    recorded = json.loads((run_dir / 'metrics.json').read_text())
    reference = experiment_metrics(simulate(parameters.graph_values())).as_dict()
    for key in ('tracking_error_m', 'tracking_error_cruise_m'):
        for name, value in reference[key].items():
            assert recorded[key][name] == pytest.approx(value, rel=1e-9, abs=1e-12)
    for key in ('peak_abs_force_N', 'peak_abs_torque_Nm', 'torque_total_variation_Nm_per_s',
                'torque_power_share_above_cutoff'):
        assert recorded[key] == pytest.approx(reference[key], rel=1e-6)


def test_figures_and_report_are_written(default_run):
    run_dir, proc = default_run
    for name in ('fig4_path', 'fig5_velocity_references', 'fig6_control_forces',
                 'fig7_joint_torques', 'fig8_position_errors'):
        png = run_dir / f'{name}.png'
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size > 10_000
        assert f'({name}.png)' in (run_dir / 'report.md').read_text()
    report = (run_dir / 'report.md').read_text()
    assert 'chattering_free_smc.update_gain' in report
    assert report.splitlines()[0] == '# Experiment report: paper'  # the run's name
    assert 'Timing: the loop ' in report
    # the claims table: one row per claim, each with its verdict (the default run holds them)
    claims = json.loads((run_dir / 'metrics.json').read_text())['claims']
    assert [c['holds'] for c in claims] == [True, True, True]
    assert "## The paper's claims" in report and report.count('| holds |') == 3
    assert 'tracking error' in proc.stdout and 'outputs:' in proc.stdout


def test_report_regenerates_from_the_bag_alone(default_run, tmp_path):
    run_dir, _ = default_run
    proc = subprocess.run([str(BIN / 'report'), str(run_dir / 'bag'), '-o', str(tmp_path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    again = json.loads((tmp_path / 'metrics.json').read_text())
    first = json.loads((run_dir / 'metrics.json').read_text())
    assert again['tracking_error_m'] == first['tracking_error_m']


def test_forces_solved_from_the_commands_equal_the_force_topic(default_run):
    run_dir, _ = default_run
    record = read_record(run_dir / 'bag')
    values = record_parameters(record)
    solved = task_forces(dataclasses.replace(record, force=None), values)
    both = ~(np.isnan(solved).any(axis=1) | np.isnan(record.force).any(axis=1))
    assert both.sum() >= len(record.t) - 1
    assert np.abs(solved[both] - record.force[both]).max() < 1e-6 * np.abs(record.force).max()


def test_thinned_evaluation_and_clock_topics_keep_the_loop_and_the_metrics(default_run, tmp_path):
    every = 10
    proc = subprocess.run([str(BIN / 'experiment'), '--runs-dir', str(tmp_path), '--name',
                           'thin', '--quiet', '--composed', '--set',
                           f'evaluation_period_samples.lock_step={every}', '--set',
                           f'clock_period_samples={every}'],
                          capture_output=True, text=True, timeout=300, env=ENV)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    samples = len(simulate(parameters.graph_values()).t)
    with AnyReader([tmp_path / 'thin' / 'bag']) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    for topic in PER_PERIOD:
        thinned = topic.startswith(('/plant/', '/controller/', '/clock'))
        assert counts[topic] == (math.ceil(samples / every) if thinned else samples), topic
    thin = json.loads((tmp_path / 'thin' / 'metrics.json').read_text())
    full = json.loads((default_run[0] / 'metrics.json').read_text())
    # the same loop: identical torques; the tip from the encoders is within their resolution
    for key in ('torque_total_variation_Nm_per_s', 'peak_abs_torque_Nm', 'peak_abs_force_N'):
        assert thin[key] == pytest.approx(full[key], rel=1e-6)
    for name in ('rms', 'max'):
        assert thin['tracking_error_m'][name] == pytest.approx(
            full['tracking_error_m'][name], abs=2e-5)


# real time on a shared host: the loop may miss periods; these tests are about the recording
LENIENT_LOOP = ['--set', 'loop_criteria.min_in_time_share=0.0',
                '--set', 'loop_criteria.max_missed_periods=1000000',
                '--set', 'loop_criteria.max_torque_off_periods=1000000',
                '--set', 'loop_criteria.max_tracking_error=1.0']


def test_real_time_experiment_records_everything_and_reports_tracking(tmp_path):
    proc = subprocess.run([str(BIN / 'experiment'), '--runs-dir', str(tmp_path), '--name',
                           'rt', '--quiet', '--composed', '--set', 'time_mode=real_time',
                           # the composed process (pinned to one CPU) sits near the default
                           # runaway budget on its own: this test is about the recording
                           '--set', 'scheduling.runaway_budget=1.5', *LENIENT_LOOP],
                          capture_output=True, text=True, timeout=300, env=ENV)
    # a host too slow for the composed 1 ms loop fails it, saying so (the recording holds),
    # or its one thread, busy for a whole watchdog window, is demoted and the run stopped
    facts = json.loads((tmp_path / 'rt' / 'run.json').read_text())
    if 'runaway' in proc.stderr and 'the run is stopped' in proc.stderr:
        assert proc.returncode == 1
        assert facts['runaway'] and facts['runaway'][0].startswith('plant: runaway'), facts
        assert read_record(tmp_path / 'rt' / 'bag').counts['/joint_states'] > 0  # closed
        return
    if 'experiment: no report:' in proc.stderr:  # the controller answered almost nothing
        assert proc.returncode == 1 and 'Traceback' not in proc.stderr, proc.stderr
        assert int(facts['plant_loop']['torque_off_periods']) > 0  # the arm held safe
        return
    loop_failed = 'experiment: the loop failed' in proc.stderr
    assert proc.returncode == (1 if loop_failed else 0), proc.stdout + proc.stderr
    samples = len(simulate(parameters.graph_values()).t)
    assert facts['time_mode'] == 'real_time'
    # every sample was published or, when the plant woke after its deadline had passed, is
    # counted as missed (the arm integrated over the gap): none silently lost
    loop = facts['plant_loop']
    assert facts['published_counts']['joint_states'] + int(loop['missed_periods']) == samples
    assert int(loop['sample']) == samples - 1
    assert facts['scheduling']['plant']['policy'] in ('fifo', 'other')
    assert facts['scheduling']['recorder']  # this process's own, always known
    for got in facts['scheduling'].values():  # one type per entry, as the recorder's (a
        if got:  # node whose status never came, on a slow host, has none)
            assert isinstance(got['memory_locked'], bool) and isinstance(got['priority'], int)
    assert facts['missing_messages'] == {}  # a second of history covers this host's stalls
    # the setpoints lie on their own grid in real time: the report interpolates them to
    # each state's stamp; how closely real time tracks depends on how this shared machine
    # keeps 1 kHz (bench/realtime.py), so only a loop that tracks the line is required
    metrics = json.loads((tmp_path / 'rt' / 'metrics.json').read_text())
    if loop_failed:
        assert metrics['loop_failures'] == facts['loop_failures'] != []
        return
    if math.isnan(metrics['tracking_error_cruise_m']['rms']):  # no answer in the cruise
        assert int(loop['torque_off_periods']) > 0  # on a host too slow: the arm held safe
        return
    reference = experiment_metrics(simulate(parameters.graph_values())).as_dict()
    # tracking as tight as the paper's only from a loop that kept its deadlines by the
    # default criteria; a host that missed periods or held the arm safe (lenient here) gets
    # a loop that stays bounded
    timing = dataclasses.replace(LoopCriteria.of(parameters.node_values('plant')),
                                 max_tracking_error_m=math.inf)
    timing_failures = loop_failures(timing, True, loop, facts['tracking_error_max_m'])
    bound = 0.1 if timing_failures else 0.02
    assert 0.5 * reference['tracking_error_m']['rms'] < metrics['tracking_error_m']['rms'] \
        < bound, timing_failures


def test_a_node_that_fails_to_start_fails_the_experiment(tmp_path, monkeypatch, capfd):
    real = processes.node_command

    def broken(executable, use_ros2):
        return ['false'] if executable == 'controller' else real(executable, use_ros2)

    monkeypatch.setattr(processes, 'node_command', broken)
    monkeypatch.delenv('ROS_DOMAIN_ID')  # a domain of its own, restored afterwards
    code = cli.main(['--runs-dir', str(tmp_path), '--name', 'broken', '--quiet',
                     '--launcher', 'executables'])
    assert code == 1
    assert 'controller exited with code 1' in capfd.readouterr().err


def test_bad_parameter_is_refused_before_anything_starts(tmp_path, capfd):
    code = cli.main(['--runs-dir', str(tmp_path), '--set', 'period=-1.0'])
    assert code == 2
    assert "parameter 'period' = -1.0" in capfd.readouterr().err
    assert not any(tmp_path.iterdir())


def start_experiment_process(tmp_path, name, *extra):
    proc = subprocess.Popen([str(BIN / 'experiment'), '--runs-dir', str(tmp_path), '--name',
                             name, *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=ENV)
    deadline = time.monotonic() + 60
    while sorted(node_processes(proc.pid)) != ['controller', 'plant', 'trajectory']:
        assert proc.poll() is None, proc.communicate()  # the three nodes are not all up yet
        assert time.monotonic() < deadline
        time.sleep(0.05)
    return proc


def test_a_node_dying_mid_run_fails_the_experiment_and_stops_the_rest(tmp_path):
    proc = start_experiment_process(tmp_path, 'killed', '--set', 'path.hold_duration=20.0')
    kids = descendants_of(proc.pid)
    controller = node_processes(proc.pid)['controller']
    time.sleep(1.0)
    os.kill(controller, signal.SIGKILL)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1
    # (-9 for the node itself; ros2 run exits with 247 for a child killed by SIGKILL)
    assert re.search(r'controller exited with code (-9|247)', err), err
    assert not [pid for pid in kids if alive(pid)]


@pytest.mark.parametrize('stop_signal', [signal.SIGINT, signal.SIGTERM])
def test_interrupting_the_experiment_stops_every_child_and_closes_the_bag(tmp_path, stop_signal):
    proc = start_experiment_process(tmp_path, 'interrupted', '--set', 'path.hold_duration=20.0')
    kids = descendants_of(proc.pid)
    bag = tmp_path / 'interrupted' / 'bag'
    deadline = time.monotonic() + 60
    while 'experiment: started' not in (proc.stderr.readline() if proc.poll() is None
                                        else 'experiment: started'):
        assert time.monotonic() < deadline
    time.sleep(0.5)
    proc.send_signal(stop_signal)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert not [pid for pid in kids if alive(pid)]
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert 0 < counts['/joint_states'] < 22_000
    # the plant stops first and the others deliver what they have: the bag is consistent
    assert 0 <= counts['/joint_states'] - counts['/joint_commands'] <= 1


def test_interrupting_a_real_time_run_does_not_wait_for_the_rest_of_the_path(tmp_path):
    """After the plant stops, a real-time trajectory goes on publishing its path on schedule:
    the drain before the others are stopped takes what answers the plant's last samples and
    does not wait for a quiet that would come only at the path's end."""
    proc = start_experiment_process(tmp_path, 'rt', '--set', 'time_mode=real_time',
                                    '--set', 'path.hold_duration=30.0')
    deadline = time.monotonic() + 60
    while 'experiment: started' not in (proc.stderr.readline() if proc.poll() is None
                                        else 'experiment: started'):
        assert time.monotonic() < deadline
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    with AnyReader([tmp_path / 'rt' / 'bag']) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    # a setpoint a millisecond: the trajectory stopped within seconds of the plant (each stop
    # takes 2 s at most, the drain between them 0.5 s), not with its path 30 s later
    assert counts['/joint_states'] > 0, counts
    assert counts['/setpoint/pose'] - counts['/joint_states'] < 10_000, counts


USAGE_METAVAR = 'Call \\`ros2 <command> -h\\` for more detailed usage.'  # ros2cli's verb metavar


def _ros2_without_bag(folder: Path) -> Path:
    """A ``ros2`` on PATH as a ros-core install has it: it knows this package (``pkg prefix``,
    ``run``) but has no ``bag`` verb."""
    stub = folder / 'ros2'
    stub.write_text(f'''#!/bin/sh
if [ "$1 $2 $3" = "pkg prefix scara_smc" ]; then echo {sys.prefix}; exit 0; fi
if [ "$1 $2" = "run scara_smc" ]; then exe=$3; shift 3; exec "{BIN}/$exe" "$@"; fi
echo "ros2: error: argument {USAGE_METAVAR}: invalid choice: '$1' (choose from 'pkg', 'run')" >&2
exit 2
''')
    stub.chmod(0o755)
    return folder


def test_ros2_without_the_bag_verb_runs_with_the_built_in_recorder(tmp_path):
    (tmp_path / 'bin').mkdir()
    stubs = _ros2_without_bag(tmp_path / 'bin')
    env = dict(ENV, PATH=f"{stubs}:{ENV['PATH']}")
    proc = subprocess.run([str(BIN / 'experiment'), '--runs-dir', str(tmp_path), '--name', 'r',
                           '--no-report'], capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'ros2 run' in proc.stderr  # the nodes were started through the stub
    assert ('recording with the built-in recorder (no ros2 bag verb (rosbag2 is not installed'
            in proc.stderr), proc.stderr
    assert 'Call `ros2' not in proc.stderr  # argparse's garbled words are not passed on
    facts = json.loads((tmp_path / 'r' / 'run.json').read_text())
    assert facts['recorder'].startswith('built-in recorder')
    assert facts['missing_messages'] == {}
    assert read_record(tmp_path / 'r' / 'bag').parameters is not None


def test_a_bag_recorded_elsewhere_gets_the_runs_parameters(default_run, tmp_path):
    import shutil

    import yaml
    run_dir, _ = default_run
    bag = tmp_path / 'bag'
    shutil.copytree(run_dir / 'bag', bag)
    metadata = yaml.safe_load((bag / 'metadata.yaml').read_text())
    custom = metadata['rosbag2_bagfile_information'].pop('custom_data')
    (bag / 'metadata.yaml').write_text(yaml.safe_dump(metadata))  # as ros2 bag leaves it
    assert read_record(bag).parameters is None
    proc = subprocess.run([str(BIN / 'report'), str(bag), '-o', str(tmp_path / 'out'),
                           '--no-animation'], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert ('the bag does not hold the parameters of plant, trajectory, controller: the '
            'package defaults are assumed') in proc.stderr, proc.stderr
    recording.add_custom_data(bag, custom)
    assert read_record(bag).parameters == read_record(run_dir / 'bag').parameters
    assert assumed_parameters(read_record(bag)) == []


def test_progress_shows_no_real_time_factor_before_it_means_something():
    progress = Progress(2501, 0.001, quiet=False, terminal=True)
    progress.show(300)  # within the first instant: no factor (it would be 300x)
    line = str(progress.bar)
    assert 't =   0.299 / 2.500 s' in line and 'x real time' not in line
    progress.started -= 1.0  # a second later
    progress.show(1300)
    assert re.search(r' 1\.(29|30)x real time', str(progress.bar))
    progress.close()


def test_the_bag_says_what_the_nodes_ran_with(default_run):
    import yaml
    run_dir, _ = default_run
    info = yaml.safe_load((run_dir / 'bag' / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']
    assert info['ros_distro'] == os.environ.get('ROS_DISTRO', 'jazzy')
    stored = read_record(run_dir / 'bag').parameters
    ran_with = yaml.safe_load((run_dir / 'parameters.yaml').read_text())
    assert stored['plant']['autostart'] is False and stored['plant']['after_run'] == 'idle'
    for node in ('plant', 'trajectory', 'controller'):
        assert stored[node]['required_subscriber'] == '/' + plan.OBSERVER_NAME
        assert ran_with[node]['ros__parameters']['required_subscriber'] == \
            stored[node]['required_subscriber']


def test_report_leaves_out_foreign_and_repeated_joint_states_and_says_so(default_run, tmp_path):
    """A bag with a JointState of other joints and a repeated sample (a second publisher)
    is reported with those left out and the run marked as not clean."""
    import shutil

    import yaml
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    run_dir, _ = default_run
    source = run_dir / 'bag'
    bag = tmp_path / 'bag'
    store = get_typestore(Stores.ROS2_JAZZY)
    custom = yaml.safe_load((source / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']['custom_data']
    with AnyReader([source]) as reader, Writer(bag, version=9,
                                               storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {c.topic: writer.add_connection(c.topic, c.msgtype, typestore=store)
                       for c in reader.connections}
        for key, value in custom.items():
            writer.set_custom_data(key, value)
        first = True
        for connection, time_ns, raw in reader.messages():
            writer.write(connections[connection.topic], time_ns, raw)
            if connection.topic == '/joint_states' and first:  # after sample 0:
                first = False
                writer.write(connections[connection.topic], time_ns, raw)  # a repeat
                msg = reader.deserialize(raw, connection.msgtype)
                msg.name, msg.position = ['wrist_joint'], np.zeros(1)
                msg.velocity, msg.effort = np.zeros(1), np.zeros(1)
                writer.write(connections[connection.topic], time_ns,
                             store.serialize_cdr(msg, connection.msgtype))
    proc = subprocess.run([str(BIN / 'report'), str(bag), '-o', str(tmp_path / 'out')],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert 'without the joints' in proc.stderr and 'repeat a stamp' in proc.stderr
    result = json.loads((tmp_path / 'out' / 'metrics.json').read_text())
    clean = json.loads((run_dir / 'metrics.json').read_text())
    assert result['complete'] is False and clean['complete'] is True
    assert result['samples'] == clean['samples']  # the bag's samples, each once
    assert result['tracking_error_m'] == clean['tracking_error_m']
    assert 'Not a clean run' in (tmp_path / 'out' / 'report.md').read_text()
    shutil.rmtree(tmp_path / 'out')


def test_the_bag_draws_the_arm_without_tf(default_run):
    """robot_description once, the arm's markers and the desired point on every
    marker_period_samples-th sample, the path once (latched): what a viewer needs from the
    bag."""
    from scara_smc.params import build
    run_dir, _ = default_run
    values = parameters.graph_values()
    every = values['plant']['marker_period_samples']
    samples = len(simulate(values).t)
    with AnyReader([run_dir / 'bag']) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        description = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()
                       if c.topic == '/robot_description']
        arms = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()
                if c.topic == '/plant/markers']
    assert len(description) == 1
    assert description[0].data == build.robot_description(typed('plant', values['plant']))
    assert counts['/plant/markers'] == -(-samples // every)
    assert counts['/trajectory/markers'] == -(-samples // every)
    assert counts['/trajectory/path_markers'] == 1
    start = values['trajectory']['path.start']
    tip = arms[0].markers[0].points[-1]
    assert (tip.x, tip.y) == pytest.approx(start, abs=1e-4)  # at rest on the path's start
    assert arms[0].markers[0].header.frame_id == 'base_link'


def test_the_report_animates_the_run_and_says_what_it_cost(default_run, tmp_path):
    from PIL import Image
    run_dir, _ = default_run
    result = json.loads((run_dir / 'metrics.json').read_text())
    with Image.open(run_dir / 'animation.gif') as gif:
        frames = gif.n_frames
        first = np.asarray(gif.convert('RGB'))
        gif.seek(frames - 1)
        last = np.asarray(gif.convert('RGB'))
    # the arm moved: the moving artists are redrawn on every frame (over the still parts)
    assert (first != last).any(axis=2).sum() > 500
    duration = result['samples'] * 0.001
    assert frames == pytest.approx(duration * 12, abs=2)  # real time at 12 frames/s
    assert '](animation.gif)' in (run_dir / 'report.md').read_text()
    timing = result['report_timing']  # Figs. 5-8 are drawn beside the animation
    assert timing['total_s'] >= timing['figures_s'] >= timing['animation_s'] > 0
    proc = subprocess.run([str(BIN / 'report'), str(run_dir / 'bag'), '-o', str(tmp_path),
                           '--no-animation'], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert not (tmp_path / 'animation.gif').exists()
    assert 'animation_s' not in json.loads((tmp_path / 'metrics.json').read_text())[
        'report_timing']


def test_a_disk_that_fills_while_the_report_is_written_leaves_the_metrics_and_no_half_file(
        default_run, tmp_path):
    """The report's process may write files of at most 20 kB (RLIMIT_FSIZE: a write past it
    fails as on a full disk): the first figure does not fit. One line, exit 1; metrics.json
    (written first) is whole; no figure, animation or temporary file is left half written."""
    import resource

    def small_disk() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # the write fails instead (EFBIG)
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))
    run_dir, _ = default_run
    proc = subprocess.run([str(BIN / 'report'), str(run_dir / 'bag'), '-o', str(tmp_path)],
                          capture_output=True, text=True, timeout=120, preexec_fn=small_disk)
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('report: ') and 'too large' in lines[0], \
        proc.stderr
    written = json.loads((tmp_path / 'metrics.json').read_text())
    assert written['samples'] == json.loads((run_dir / 'metrics.json').read_text())['samples']
    assert sorted(path.name for path in tmp_path.iterdir()) == ['metrics.json']


def test_a_run_that_misses_a_loop_criterion_fails_in_one_line_and_says_why(tmp_path):
    """Lock-step, bit for bit the default run, with a tracking bound it cannot meet: exit 1,
    one line naming the figure and the parameter; run.json, metrics.json and report.md say
    the same; the bag is complete."""
    proc = subprocess.run([str(BIN / 'experiment'), '--runs-dir', str(tmp_path), '--name',
                           'strict', '--quiet', '--no-animation',
                           '--set', 'loop_criteria.max_tracking_error=0.001'],
                          capture_output=True, text=True, timeout=300, env=ENV)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    lines = [line for line in proc.stderr.splitlines() if 'the loop failed' in line]
    assert len(lines) == 1
    assert 'largest tracking error' in lines[0] and '> 1 mm' in lines[0]
    assert 'loop_criteria.max_tracking_error' in lines[0]
    run = json.loads((tmp_path / 'strict' / 'run.json').read_text())
    metrics = json.loads((tmp_path / 'strict' / 'metrics.json').read_text())
    assert run['loop_failures'] == metrics['loop_failures'] and len(run['loop_failures']) == 1
    # the bound is on the arm's error measured from the bag (every sample answered here:
    # the report's figure), which the controller's own figure (from its encoders) agrees with
    error_mm = run['tracking_error_max_m'] * 1e3
    assert error_mm == pytest.approx(metrics['tracking_error_m']['max'] * 1e3, rel=1e-9)
    assert error_mm == pytest.approx(
        float(run['controller_loop']['error_max_m']) * 1e3, abs=0.05)
    assert metrics['complete'] is False and f'{error_mm:.2f} mm' in lines[0]
    # a controller that reports no error changes nothing: the verdict is the arm's
    record = read_record(tmp_path / 'strict' / 'bag')
    lying = dataclasses.replace(record, controller_loop={**record.controller_loop,
                                                         'error_max_m': '0.0'})
    assert bag_loop_failures(lying, record_parameters(lying)) == run['loop_failures']
    # and an arm held on the path passes it whatever the controller says
    on_path = dataclasses.replace(lying, q_true=None, q_measured=inverse_kinematics_of(
        record.x_desired, record_parameters(record)))
    assert bag_loop_failures(on_path, record_parameters(on_path)) == []
    assert (tmp_path / 'strict' / 'report.md').read_text().splitlines()[2].startswith(
        '**The loop failed**: largest tracking error')
    assert run['exit_codes'] == {'plant': 0, 'trajectory': 0, 'controller': 0}


def inverse_kinematics_of(points: np.ndarray, values) -> np.ndarray:
    """Joint angles (rad) that put the tip on each point (NaN where a point is NaN)."""
    arm = build.arm_parameters(typed('plant', values['plant']).arm)
    return np.array([inverse_kinematics(arm, (x, y)) if np.isfinite([x, y]).all()
                     else (np.nan, np.nan) for x, y in points])


def test_progress_in_a_log_file_is_whole_lines(capsys):
    """stderr not a terminal (a log, CI): a line at 0, 25, 50, 75 and 100 % of the run, and
    no carriage return."""
    progress = Progress(total_samples=2501, period=0.001, quiet=False)
    for samples in [*range(0, 2501, 50), 2501]:
        progress.show(samples)
    progress.close()
    err = capsys.readouterr().err
    assert '\r' not in err, repr(err)
    lines = err.splitlines()
    shares = [int(line.split('(')[1].split('%')[0]) for line in lines]
    assert len(shares) == 5 and all(25 * k <= share <= 25 * k + 2  # 50-sample steps
                                    for k, share in enumerate(shares)), lines
    assert lines[-1].startswith('experiment: t = 2.500 / 2.500 s')


def test_a_node_that_exits_with_an_error_is_named_with_its_reason(tmp_path):
    """The node's last error log line is the first line of the failure (a plant that caught
    an intruder before this process did says which)."""
    import os
    line = ("[ERROR] [1797595824.87] [plant]: intruder: /rogue publishes on /joint_commands "
            "(expected: /controller); the run is stopped")
    child = processes.Child('plant', ['sh', '-c', f"echo '[INFO] [1.0] [plant]: started'; "
                                                  f"echo '{line}'; exit 1"],
                            tmp_path / 'plant.log', dict(os.environ))
    assert child.wait(timeout=30) == 1
    with pytest.raises(plan.ExperimentError) as failure:
        child.check()
    first = str(failure.value).splitlines()[0]
    assert first.startswith('plant exited with code 1: intruder: /rogue publishes on '
                            '/joint_commands'), first


def test_a_node_that_does_not_exit_when_asked_is_killed_and_said_so(tmp_path):
    def sleeper(on_sigint: str) -> list[str]:  # (stacks on STACKS_SIGNAL, as a node)
        return [sys.executable, '-c', 'import faulthandler, signal, time; '
                f'faulthandler.register({int(STACKS_SIGNAL)}, all_threads=True); '
                f'signal.signal(signal.SIGINT, signal.{on_sigint}); '
                "print('ready', flush=True); time.sleep(60)"]
    log = tmp_path / 'plant.log'
    stubborn = processes.Child('plant', sleeper('SIG_IGN'), log, dict(os.environ))
    quick = processes.Child('controller', sleeper('SIG_DFL'), tmp_path / 'controller.log',
                            dict(os.environ))
    deadline = time.monotonic() + 30.0
    for child in (stubborn, quick):
        while 'ready' not in child.log.read_text():  # (its SIGINT handling is set)
            assert time.monotonic() < deadline, child.log.read_text()
            time.sleep(0.02)
    codes = processes.stop_children([stubborn, quick], timeout=0.5)
    assert codes == {'plant': -9, 'controller': -2}
    assert stubborn.killed_after >= 0.5 and quick.killed_after is None
    assert 'most recent call first' in log.read_text()  # its stacks, before the kill
    line = processes.killed_line(stubborn)
    assert line.startswith('experiment: plant had not exited') and 'killed (SIGKILL)' in line
    assert str(log) in line


def test_the_figures_drawn_beside_the_animation_are_whole_and_their_errors_reach_the_report(
        default_run, tmp_path):
    """Figs. 5-8 come from a forked child process: PNG files like the parent's, and a child
    that cannot write raises its own error in the parent, which leaves no child behind."""
    import multiprocessing

    from PIL import Image

    from scara_smc.records.bag_analysis import read_record, record_parameters
    from scara_smc.records.figures import FiguresBeside
    run_dir, _ = default_run
    record = read_record(run_dir / 'bag')
    values = record_parameters(record)
    with FiguresBeside(record, values, tmp_path) as beside:
        figures = beside.result()
    assert [path.name for path in figures] == ['fig5_velocity_references.png',
                                               'fig6_control_forces.png',
                                               'fig7_joint_torques.png',
                                               'fig8_position_errors.png']
    for path in figures:
        with Image.open(path) as image:
            assert image.format == 'PNG' and image.size == Image.open(
                run_dir / path.name).size
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in figures)
    beside = FiguresBeside(record, values, tmp_path / 'missing')
    with pytest.raises(FileNotFoundError, match='missing'):
        beside.result()
    beside.close()
    assert multiprocessing.active_children() == []
