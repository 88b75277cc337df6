"""The vectorised gain sweep: same runs as the simulator, a correct Pareto front."""
import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from scara_smc import build, parameters
from scara_smc.simulate import experiment_metrics, simulate
from scara_smc.sweep import pareto_front, sweep

BIN = Path(sys.executable).parent


@pytest.mark.parametrize('law', list(build.LAWS))
def test_a_swept_run_is_the_simulators_run(law):
    values = parameters.graph_values(overrides={'control_law': law})
    reference = experiment_metrics(simulate(values))
    other = {'chattering_free_smc': 'update_gain', 'sign_smc': 'switching_gain',
             'boundary_layer_smc': 'switching_gain', 'cartesian_pd': 'stiffness',
             'computed_torque': 'damping'}[law]
    base = np.array(values['controller'][f'{law}.{other}'])
    result = sweep(values, law, {other: np.vstack([base, 2 * base, base])})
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
