"""The vectorised gain sweep: same runs as the simulator, a correct Pareto front."""
import csv
import json
import subprocess
from dataclasses import fields

import numpy as np
import pytest
from graph_support import BIN
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from scara_smc.params import build, definitions, parameters
from scara_smc.sim import compiled
from scara_smc.sim.simulate import experiment_metrics, simulate
from scara_smc.sim.sweep import pareto_front, sweep, sweep_runs

# the arms' dynamics compiled (when numba is installed) and in numpy arrays
DYNAMICS = [pytest.param(True, id='compiled', marks=pytest.mark.skipif(
    not compiled.available(), reason='numba is not installed')),
    pytest.param(False, id='numpy')]


@pytest.mark.parametrize('dynamics_compiled', DYNAMICS)
@pytest.mark.parametrize('law', list(build.LAWS))
def test_a_swept_run_is_the_simulators_run(law, dynamics_compiled):
    values = parameters.graph_values(overrides={'control_law': law})
    reference = experiment_metrics(simulate(values))
    # the law's first per-axis gain other than the saturation, doubled in the second run
    other = next(gain.name for gain in fields(build.LAWS[law].Gains)
                 if gain.name != 'force_limit'
                 and definitions.definitions()[f'{law}.{gain.name}'].is_array)
    base = np.array(values['controller'][f'{law}.{other}'])
    result = sweep(values, law, {other: np.vstack([base, 2 * base, base])},
                   compiled=dynamics_compiled)
    assert result.rms_error[0] == pytest.approx(reference.tracking.rms, rel=1e-9)
    assert result.max_error[0] == pytest.approx(reference.tracking.max, rel=1e-9)
    assert result.torque_variation[0] == pytest.approx(sum(reference.torque_variation_rate),
                                                       rel=1e-9)
    assert result.rms_error[2] == result.rms_error[0]  # runs are independent of their rows
    assert result.rms_error[1] != result.rms_error[0]


@settings(max_examples=200, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(1, 40), st.just(2)),
              elements=st.floats(0, 100, allow_nan=False)))
def test_pareto_front_is_exactly_the_non_dominated_set(costs):
    front = pareto_front(costs)
    assert front.any()

    def dominates(a, b):
        return np.all(a <= b) and np.any(a < b)

    for i in range(len(costs)):
        dominated = any(dominates(costs[j], costs[i]) for j in range(len(costs)))
        assert front[i] == (not dominated)


def test_sweep_command_writes_the_grid_and_the_front(tmp_path):
    proc = subprocess.run([str(BIN / 'sweep'), '--factors', '0.5,2', '--no-progress', '-o',
                           str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader(open(tmp_path / 'sweep.csv')))
    assert len(rows) == 1 + 2 ** 3  # the configured gains, then the grid
    assert float(rows[0]['update_gain_x']) == 0.05
    assert any(r['pareto'] == '1' for r in rows)
    assert (tmp_path / 'pareto.png').stat().st_size > 10_000
    assert 'runs/s' in proc.stdout


@pytest.mark.parametrize('dynamics_compiled', DYNAMICS)
def test_plants_varied_per_run_are_the_simulators_plants(dynamics_compiled):
    values = parameters.graph_values()
    plant = {'payload_mass': np.array([0.0, 1.5]), 'friction_scale': np.array([1.0, 0.5]),
             'encoder_counts_per_revolution': np.array([153600, 40000]),
             'tip_disturbance_force': np.array([0.0, 5.0])}
    result = sweep(values, 'chattering_free_smc', {}, plant=plant, compiled=dynamics_compiled)
    for i in range(2):
        overrides = {'payload_mass': 1.5 * i, 'friction_scale': 1.0 - 0.5 * i,
                     'encoder_counts_per_revolution': [153600, 40000][i],
                     'tip_disturbance_force': [5.0 * i, 5.0 * i]}
        reference = experiment_metrics(simulate(parameters.graph_values(overrides=overrides)))
        assert result.rms_error[i] == pytest.approx(reference.tracking.rms, rel=1e-9)
        assert result.max_error[i] == pytest.approx(reference.tracking.max, rel=1e-9)


def test_runs_of_different_delays_are_stepped_apart_and_put_back_in_order():
    values = parameters.graph_values(overrides={'control_law': 'sign_smc'})
    delays = np.array([2, 0, 2])
    result = sweep_runs(values, 'sign_smc', {}, {'measurement_delay_samples': delays},
                        chunk_runs=1)
    for i, delay in enumerate(delays):
        reference = experiment_metrics(simulate(parameters.graph_values(overrides={
            'control_law': 'sign_smc', 'measurement_delay_samples': int(delay)})))
        assert result.rms_error[i] == pytest.approx(reference.tracking.rms, rel=1e-9)
    assert result.plant['measurement_delay_samples'].tolist() == [2, 0, 2]


def _csv(path):
    return list(csv.reader(open(path)))


def test_the_sweep_on_two_local_dask_workers_equals_the_sweep_here(tmp_path):
    common = ['--law', 'boundary_layer_smc', '--gains', 'switching_gain', '--factors',
              '0.5,1.5,3', '--no-progress']
    here = subprocess.run([str(BIN / 'sweep'), *common, '-o', str(tmp_path / 'here')],
                          capture_output=True, text=True, timeout=300)
    dask = subprocess.run([str(BIN / 'sweep'), *common, '--workers', '2', '--chunk-runs', '1',
                           '-o', str(tmp_path / 'dask')], capture_output=True, text=True,
                          timeout=300)
    assert here.returncode == 0 and dask.returncode == 0, here.stderr + dask.stderr
    assert 'on 2 local Dask worker(s)' in dask.stdout
    assert _csv(tmp_path / 'dask' / 'sweep.csv') == _csv(tmp_path / 'here' / 'sweep.csv')


def test_a_robustness_study_compares_every_law_over_the_same_seeded_plants(tmp_path):
    args = [str(BIN / 'sweep'), '--vary', 'payload_mass=0:2', '--vary',
            'measurement_delay_samples=0:2', '--samples', '6', '--seed', '3',
            '--laws', 'chattering_free_smc,cartesian_pd', '--no-progress']
    first = subprocess.run(args + ['-o', str(tmp_path / 'a')], capture_output=True, text=True,
                           timeout=300)
    again = subprocess.run(args + ['-o', str(tmp_path / 'b')], capture_output=True, text=True,
                           timeout=300)
    assert first.returncode == 0 and again.returncode == 0, first.stderr + again.stderr
    rows = _csv(tmp_path / 'a' / 'robustness.csv')
    assert rows[0][:4] == ['law', 'plant', 'payload_mass', 'measurement_delay_samples']
    assert [r[0] for r in rows[1:]] == ['chattering_free_smc'] * 6 + ['cartesian_pd'] * 6
    plants = [r[2:4] for r in rows[1:7]]
    assert plants == [r[2:4] for r in rows[7:]]  # the same plants for every law
    assert len({p[0] for p in plants}) == 6 and {p[1] for p in plants} <= {'0', '1', '2'}
    assert rows == _csv(tmp_path / 'b' / 'robustness.csv')  # seeded
    summary = json.loads((tmp_path / 'a' / 'robustness.json').read_text())
    median, _, worst = summary['laws']['chattering_free_smc']['rms_error']
    assert 0 < median <= worst < 5e-3
    assert (tmp_path / 'a' / 'robustness.png').stat().st_size > 10_000


@pytest.mark.parametrize('vary, named', [('payload_mass=-1:2', "'payload_mass'"),
                                         ('arm.p1=1:2', "'arm.p1' cannot vary"),
                                         ('payload_mass=2', 'NAME=LOW:HIGH')])
def test_a_bad_variation_is_refused_in_one_line_naming_it(tmp_path, vary, named):
    proc = subprocess.run([str(BIN / 'sweep'), '--vary', vary, '-o', str(tmp_path)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and named in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize('tool, arguments, named', [
    ('sweep', ['--vary', 'payload_mass=0:1', '--samples', '0'], '--samples'),
    ('sweep', ['--vary', 'payload_mass=0:1', '--samples', '-1'], '--samples'),
    ('sweep', ['--vary', 'payload_mass=0:1', '--grid', '-3'], '--grid'),
    ('sweep', ['--chunk-runs', '0'], '--chunk-runs'),
    ('sweep', ['--workers', '0'], '--workers'),
    ('sweep', ['--factors', 'nan,1'], 'finite and > 0'),
    ('sweep', ['--factors', '0,1'], 'finite and > 0'),
    ('sweep', ['--factors', '0.5:2:3000'], 'more than 1000000'),  # 2.7e10 runs: no allocation
    ('sweep', ['--factors', '1000'], 'chattering_free_smc.sliding_slope'),
    ('sweep', ['--vary', 'payload_mass=0:1', '--laws', ','], '--laws'),
    ('compare', ['--laws', ','], '--laws'),
    ('compare', ['--scenarios', ''], '--scenarios'),
    ('experiment', ['--timeout', '-1'], '--timeout'),
    ('experiment', ['--external-timeout', '-5'], '--external-timeout'),
    ('experiment', ['--namespace', 'arm/1st'], '--namespace'),
])
def test_a_value_out_of_range_on_the_command_line_is_refused_naming_it(tmp_path, tool,
                                                                       arguments, named):
    proc = subprocess.run([str(BIN / tool), *arguments, *(['-o', str(tmp_path / 'o')]
                                                          if tool != 'experiment' else [])],
                          capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert proc.returncode == 2 and 'Traceback' not in proc.stderr, proc.stderr
    assert named in proc.stderr.strip().splitlines()[-1], proc.stderr
    assert not (tmp_path / 'o').exists() and not (tmp_path / 'runs').exists()
