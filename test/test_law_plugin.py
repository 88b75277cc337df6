"""A law of another package: one module, registered as a ``scara_smc.laws`` entry point,
runs through simulate, the sweep and the node graph with its own gains' definitions."""
import csv
import json
import subprocess

import pytest
import yaml
from graph_support import BIN, installed_distribution

from scara_smc.nodes.ros_env import without_domain_id

LAW = 'throwaway_pd'


@pytest.fixture(scope='module')
def plugin_env(tmp_path_factory):
    """An environment in which the helper law is an installed distribution's entry point."""
    return installed_distribution(tmp_path_factory.mktemp('site'), 'throwaway_law',
                                  ['throwaway_law.py'],
                                  f'[scara_smc.laws]\n{LAW} = throwaway_law:ThrowawayPd\n',
                                  without_domain_id())


def run(command, env, timeout=300):
    proc = subprocess.run([str(BIN / command[0]), *command[1:]], capture_output=True,
                          text=True, timeout=timeout, env=env)
    assert proc.returncode == 0, proc.stderr
    return proc


@pytest.fixture(scope='module')
def simulated(plugin_env, tmp_path_factory):
    out = tmp_path_factory.mktemp('simulate') / 'metrics.json'
    run(['simulate', '--set', f'control_law={LAW}', '--json', str(out)], plugin_env)
    return json.loads(out.read_text())


def test_the_registered_law_and_its_gains_are_parameters(plugin_env):
    proc = run(['sweep', '--help'], plugin_env)
    assert LAW in proc.stdout
    wrong = subprocess.run([str(BIN / 'simulate'), '--set', f'control_law={LAW}',
                            '--set', f'{LAW}.stiffness=[-1.0, 2.0]'],
                           capture_output=True, text=True, timeout=120, env=plugin_env)
    assert wrong.returncode == 2 and f"'{LAW}.stiffness'" in wrong.stderr, wrong.stderr
    assert 'Traceback' not in wrong.stderr


def test_simulate_runs_the_law_within_its_bound(simulated):
    tracking = simulated['tracking_error_m']
    assert 0 < tracking['rms'] < 6e-3 and tracking['max'] < 18e-3


def test_a_sweep_of_its_gains_starts_from_the_simulators_run(plugin_env, simulated, tmp_path):
    run(['sweep', '--law', LAW, '--factors', '0.5,2', '--no-progress', '-o', str(tmp_path)],
        plugin_env)
    rows = list(csv.DictReader(open(tmp_path / 'sweep.csv')))
    assert len(rows) == 1 + 2 ** 2  # stiffness and damping, not the saturation
    assert float(rows[0]['stiffness_x']) == 2.0e5  # the law's own default
    rms = simulated['tracking_error_m']['rms']
    assert float(rows[0]['rms_error_m']) == pytest.approx(rms, rel=1e-9)
    assert len({row['rms_error_m'] for row in rows}) > 1


def test_the_node_graph_reproduces_the_simulators_run(plugin_env, simulated, tmp_path):
    run(['experiment', '--runs-dir', str(tmp_path), '--name', 'plugin', '--quiet',
         '--no-animation', '--set', f'control_law={LAW}'], plugin_env, timeout=600)
    metrics = json.loads((tmp_path / 'plugin' / 'metrics.json').read_text())
    assert metrics['complete'] and not metrics['problems'], metrics['problems']
    for key in ('rms', 'max'):
        assert metrics['tracking_error_m'][key] == pytest.approx(
            simulated['tracking_error_m'][key], rel=1e-9)
    # the run's parameter file holds the law's gains, so that it can be rerun as it was
    recorded = yaml.safe_load((tmp_path / 'plugin' / 'parameters.yaml').read_text())
    controller = next(body['ros__parameters'] for section, body in recorded.items()
                      if section.endswith('controller'))
    assert controller[LAW]['stiffness'] == [2.0e5, 1.5e5]
