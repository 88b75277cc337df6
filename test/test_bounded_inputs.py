"""Nothing a user or a peer sends makes a tool crash, exhaust the machine or lose results:
each input below, run through the real executable under an address-space limit, gives one
line and the documented exit code (2: refused before any work, 1: a run that failed)."""
import json
import resource
import shutil
import subprocess
import time

import pytest
import yaml
from graph_support import (
    BIN,
    CHILD_MEMORY_LIMIT_BYTES,
    SEPARATE,
    GraphProcesses,
    installed_distribution,
    parameter_file,
)

from scara_smc.nodes.ros_env import without_domain_id

ENV = without_domain_id()
# the laws of test/helpers/misbehaving_law.py, as entry points of another package
MISBEHAVING = {'nan_force': ('NanForce', 'force is not finite'),
               'infinite_torque': ('InfiniteTorque', 'torque is not finite'),
               'raising': ('Raising', 'raised at sample 50: ZeroDivisionError'),
               'misshapen': ('Misshapen', 'torque is not a pair of numbers')}


def run(command: list[str], env=None, timeout: float = 300, file_size: int | None = None
        ) -> subprocess.CompletedProcess:
    """``command`` (an executable of the package and its arguments) with a bounded address
    space and, given ``file_size``, files limited to that many bytes (writes past it fail
    as on a full disk)."""
    def limits() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (CHILD_MEMORY_LIMIT_BYTES,) * 2)
        if file_size is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (file_size, file_size))
    return subprocess.run([str(BIN / command[0]), *command[1:]], capture_output=True,
                          text=True, timeout=timeout, env=env or ENV, preexec_fn=limits)


def one_line(proc: subprocess.CompletedProcess, code: int, *says: str) -> str:
    """The one line of stderr (progress lines aside) of a run that ended with ``code``."""
    lines = [line for line in proc.stderr.splitlines()
             if line.strip() and not line.startswith('[')]  # compare's '[1/2] law / case'
    assert proc.returncode == code, proc.stderr
    assert len(lines) == 1 and 'Traceback' not in proc.stderr, proc.stderr
    for text in says:
        assert text in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope='module')
def law_env(tmp_path_factory):
    """An environment in which each misbehaving law is an installed package's entry point."""
    return installed_distribution(
        tmp_path_factory.mktemp('site'), 'misbehaving_laws',
        ['throwaway_law.py', 'misbehaving_law.py'], '[scara_smc.laws]\n' + ''.join(
            f'{law} = misbehaving_law:{cls}\n' for law, (cls, _) in MISBEHAVING.items()), ENV)


# --- parameters every ROS node has -----------------------------------------------------------

@pytest.mark.parametrize('setting, says', [
    ('controller:use_sim_time=true', 'use_sim_time follows time_mode'),
    ('use_sim_time=true', 'use_sim_time follows time_mode'),
    ('controller:qos_overrides./joint_states.subscription.depth=1', 'no QoS overrides'),
])
def test_a_ros_parameter_that_would_not_be_applied_is_refused(setting, says):
    one_line(run(['simulate', '--set', setting]), 2, f'--set {setting.split("=")[0]}', says)


def test_a_parameter_file_that_says_a_thing_twice_or_for_another_graph_is_refused(tmp_path):
    twice = tmp_path / 'twice.yaml'
    twice.write_text('/**:\n  ros__parameters:\n    period: 0.001\n    period: 0.002\n')
    one_line(run(['simulate', '--params-file', str(twice)]), 2, "'period' is given twice",
             'lines 3 and 4')
    other = tmp_path / 'other.yaml'
    other.write_text('/arm2/plant:\n  ros__parameters:\n    period: 0.002\n')
    one_line(run(['simulate', '--params-file', str(other)]), 2, 'arm2/plant',
             'names no node of this run')
    qos = tmp_path / 'qos.yaml'
    qos.write_text('plant:\n  ros__parameters:\n    qos_overrides:\n      /clock:\n'
                   '        publisher:\n          depth: 1\n')
    one_line(run(['simulate', '--params-file', str(qos)]), 2, 'no QoS overrides')


# --- a law that misbehaves -------------------------------------------------------------------

@pytest.mark.parametrize('law', list(MISBEHAVING))
def test_a_law_that_misbehaves_stops_the_simulation_naming_it_and_the_sample(law_env, law):
    one_line(run(['simulate', '--set', f'control_law={law}'], law_env), 1,
             f"control law '{law}'", 'sample 50', MISBEHAVING[law][1])


@pytest.mark.parametrize('law', ['nan_force', 'misshapen'])
def test_a_law_that_misbehaves_stops_the_sweep_naming_it(law_env, law, tmp_path):
    one_line(run(['sweep', '--law', law, '--factors', '0.5,2', '--no-progress', '--dynamics',
                  'numpy', '-o', str(tmp_path)], law_env), 1, f"control law '{law}'",
             'sample 50')
    assert not (tmp_path / 'sweep.csv').exists()


def test_a_law_that_misbehaves_in_the_graph_stops_the_controller_and_the_report_says_so(
        law_env, tmp_path):
    """The controller names the law and the sample and exits 1 (the plant, without
    commands, goes safe); report on the run's bag writes report.md, the claims not judged
    (their reference runs use the same law) instead of failing."""
    proc = run(['experiment', '--runs-dir', str(tmp_path), '--name', 'nan', '--quiet',
                '--set', 'control_law=nan_force'], law_env)
    assert proc.returncode == 1, proc.stderr
    assert "controller exited with code 1: control law 'nan_force' at sample 50" \
        in proc.stderr, proc.stderr
    report = run(['report', str(tmp_path / 'nan' / 'bag'), '-o', str(tmp_path / 'out'),
                  '--no-animation'], law_env)
    assert report.returncode == 0 and 'Traceback' not in report.stderr, report.stderr
    metrics = json.loads((tmp_path / 'out' / 'metrics.json').read_text())
    assert "control law 'nan_force'" in metrics['claims_failure'] and not metrics['claims']
    assert '**Not judged**' in (tmp_path / 'out' / 'report.md').read_text()


# --- work bounded before it starts -----------------------------------------------------------

@pytest.mark.parametrize('arguments, says', [
    (['--vary', 'payload_mass=0:2', '--vary', 'friction_scale=1:2', '--vary',
      'coulomb_friction=0:1', '--grid', '3000'], '--grid 3000 over 3 parameter(s)'),
    (['--vary', 'payload_mass=0:2', '--samples', '100000000'], '--samples 100000000'),
    (['--workers', '1000'], '--workers 1000'),
])
def test_a_sweep_beyond_its_bounds_is_refused_before_it_starts(arguments, says, tmp_path):
    started = time.monotonic()
    line = one_line(run(['sweep', *arguments, '-o', str(tmp_path)]), 2, says)
    assert 'more than' in line and time.monotonic() - started < 60


@pytest.fixture(scope='module')
def short_run(tmp_path_factory):
    """The bag of a complete lock-step run of the paper's experiment, without its report."""
    runs = tmp_path_factory.mktemp('runs')
    proc = run(['experiment', '--runs-dir', str(runs), '--name', 'short', '--quiet',
                '--no-report'])
    assert proc.returncode == 0, proc.stderr
    return runs / 'short' / 'bag'


def test_a_bag_whose_parameters_describe_a_day_long_run_is_reported_without_the_claims(
        short_run, tmp_path):
    """path.hold_duration 86400 s (valid by its definition) in the bag's stored parameters:
    the claims' three reference runs of 86 M samples each are left out, saying why, and the
    rest of the report is written within the memory bound."""
    bag = tmp_path / 'bag'
    shutil.copytree(short_run, bag)
    path = bag / 'metadata.yaml'
    document = yaml.safe_load(path.read_text())
    custom = document['rosbag2_bagfile_information']['custom_data']
    stored = yaml.safe_load(custom['scara_smc.parameters'])
    stored['trajectory']['path.hold_duration'] = 86400.0
    custom['scara_smc.parameters'] = yaml.safe_dump(stored)
    path.write_text(yaml.safe_dump(document))
    proc = run(['report', str(bag), '-o', str(tmp_path / 'out'), '--no-animation'])
    assert proc.returncode == 0 and 'Traceback' not in proc.stderr, proc.stderr
    metrics = json.loads((tmp_path / 'out' / 'metrics.json').read_text())
    assert 'references.max_samples' in metrics['claims_failure'], metrics['claims_failure']
    assert 'samples recorded' in ' '.join(metrics['problems'])


# --- a full disk -----------------------------------------------------------------------------

def test_a_full_disk_keeps_what_was_computed_and_names_the_file_it_could_not_write(tmp_path):
    """Files may grow to 20 kB (past it a write fails, as on a full disk): the tables fit,
    the figures do not. Each tool says which file failed and what it kept, exit 1."""
    line = one_line(run(['sweep', '--factors', '0.5,2', '--no-progress', '--dynamics', 'numpy',
                         '-o', str(tmp_path / 'sweep')], file_size=20_000), 1, 'pareto.png')
    assert 'kept: sweep.csv' in line
    assert (tmp_path / 'sweep' / 'sweep.csv').stat().st_size > 0
    assert not list((tmp_path / 'sweep').glob('.*partial'))
    line = one_line(run(['compare', '--simulate', '--laws', 'cartesian_pd', '--scenarios',
                         'nominal', '-o', str(tmp_path / 'compare')], file_size=20_000),
                    1, 'overlay_nominal.png')
    assert 'kept: comparison.csv, comparison.md' in line
    one_line(run(['simulate', '--json', str(tmp_path / 'm.json')], file_size=500), 1,
             f"cannot write {tmp_path / 'm.json'}", 'needed more than')
    assert not (tmp_path / 'm.json').exists()


def test_the_standalone_recorder_stops_when_its_disk_fills_and_leaves_a_bag_to_recover(
        tmp_path):
    """The recorder may write 1.5 MB (the run's bag is about 3 MB, in chunks of 1 MB): it
    stops once a write fails, says so in one line with exit 1, and bag_recover reads the
    chunk it wrote whole."""
    bag = tmp_path / 'bag'
    recorder = subprocess.Popen(
        [str(BIN / 'recorder'), '-o', str(bag)], stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (1536 << 10, 1536 << 10)))
    graph = None
    try:
        params = parameter_file(tmp_path / 'p.yaml', {'required_subscriber':
                                                      '/scara_smc_recorder'})
        graph = GraphProcesses(SEPARATE, params, tmp_path)  # autostart: true
        _, err = recorder.communicate(timeout=120)
    finally:
        if recorder.poll() is None:
            recorder.kill()
            recorder.wait()
        if graph is not None:
            graph.stop()
    lines = [line for line in err.splitlines() if line.strip()]
    assert recorder.returncode == 1, err
    assert len(lines) == 1 and 'recording failed: File too large' in lines[0], err
    assert f'bag_recover {bag}' in lines[0]
    recovered = run(['bag_recover', str(bag), '-o', str(tmp_path / 'recovered')], timeout=60)
    assert recovered.returncode == 0, recovered.stdout + recovered.stderr
    assert '/joint_states:' in recovered.stdout


# --- domain ids ------------------------------------------------------------------------------

@pytest.mark.parametrize('executable', ['experiment', 'plant', 'recorder'])
def test_a_domain_id_fast_dds_cannot_open_is_refused_before_any_node_starts(executable,
                                                                           tmp_path):
    arguments = {'experiment': ['--runs-dir', str(tmp_path), '--quiet'],
                 'plant': [], 'recorder': ['-o', str(tmp_path / 'bag')]}[executable]
    proc = run([executable, *arguments], env={**ENV, 'ROS_DOMAIN_ID': '233'}, timeout=60)
    lines = [line for line in (proc.stderr + proc.stdout).splitlines() if line.strip()]
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert len(lines) == 1 and "ROS_DOMAIN_ID='233'" in lines[0], lines
    assert 'Fast DDS takes 0 to 232' in lines[0]
