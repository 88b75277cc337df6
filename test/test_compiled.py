"""The compiled dynamics of sweeps: the core's own functions, the same numbers as the core."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from scara_smc.core import dynamics
from scara_smc.core.arithmetic import ARRAY, COMPILED, SHIFT_SERIES_LIMIT
from scara_smc.core.dynamics import ArmState
from scara_smc.params import build, parameters
from scara_smc.params.node_parameters import typed
from scara_smc.sim import compiled
from scara_smc.sim.sweep import sweep
from scara_smc.tools import sweep_cli

pytestmark = pytest.mark.skipif(not compiled.available(), reason='numba is not installed')


def _paper_plant(**changes):
    plant = build.plant_parameters(typed('plant', parameters.graph_values()['plant']))
    return plant if not changes else type(plant)(**{**plant.__dict__, **changes})


angles = st.floats(-np.pi, np.pi)
# velocities exactly zero half of the time: the friction's stick/slip decision
velocities = st.one_of(st.just(0.0), st.floats(-3.0, 3.0))
torques = st.floats(-300.0, 300.0)  # beyond the amplifiers' limits too


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(angles, angles, velocities, velocities, torques, torques),
                min_size=1, max_size=12),
       st.tuples(st.floats(0.0, 30.0), st.floats(0.0, 10.0)),
       st.tuples(st.floats(-50.0, 50.0), st.floats(-50.0, 50.0)))
def test_each_compiled_run_is_the_one_arm_plant_step(rows, friction, tip_force):
    plant = _paper_plant(coulomb_friction=friction, tip_force=tip_force)
    q1, q2, v1, v2, tau1, tau2 = (np.array(column) for column in zip(*rows))
    state, applied = compiled.CompiledDynamics(len(rows)).step(
        plant, ArmState((q1, q2), (v1, v2)), (tau1, tau2), 1e-3)
    for i in range(len(rows)):
        one, one_applied = dynamics.step(plant, ArmState((q1[i], q2[i]), (v1[i], v2[i])),
                                         (tau1[i], tau2[i]), 1e-3)
        got = (state.q[0][i], state.q[1][i], state.qd[0][i], state.qd[1][i],
               applied[0][i], applied[1][i])
        assert got == pytest.approx((*one.q, *one.qd, *one_applied), rel=1e-12, abs=1e-15)
        if one.qd[0] == 0.0:  # a stuck joint is stuck in both, exactly
            assert state.qd[0][i] == 0.0


@settings(max_examples=300, deadline=None)
@given(st.floats(-50.0, 50.0),
       st.floats(-2 * SHIFT_SERIES_LIMIT, 2 * SHIFT_SERIES_LIMIT) | st.floats(-1e-6, 1e-6))
def test_shifted_trig_is_cos_and_sin_of_the_shifted_angle(angle, shift):
    """Inside the series' limit and beyond it (where math.cos and math.sin take over)."""
    shifted = angle + shift
    got = COMPILED.shifted_trig((np.cos(angle), np.sin(angle)), angle, shifted)
    assert got == pytest.approx((np.cos(shifted), np.sin(shifted)), rel=0, abs=1e-15)


def test_fast_spinning_arms_take_the_plain_trigonometry_and_equal_the_one_arm_step():
    """A sub-step's stages far beyond SHIFT_SERIES_LIMIT from its start (q2' of 1000 and
    6000 rad/s over 0.25 ms: 0.25 and 1.5 rad, where the series would be off by 1e-10 and
    1e-5), beside slow ones: each run as the plant node steps it."""
    plant = _paper_plant()
    q1, q2 = np.array([0.2, 0.2, -1.0]), np.array([1.0, 1.0, 2.5])
    v1, v2 = np.array([0.5, 40.0, -300.0]), np.array([0.5, 1000.0, -6000.0])
    state, _ = compiled.CompiledDynamics(3).step(plant, ArmState((q1, q2), (v1, v2)),
                                                 (np.zeros(3), np.zeros(3)), 1e-3)
    for i in range(3):
        one, _ = dynamics.step(plant, ArmState((q1[i], q2[i]), (v1[i], v2[i])), (0.0, 0.0),
                               1e-3)
        got = (state.q[0][i], state.q[1][i], state.qd[0][i], state.qd[1][i])
        assert got == pytest.approx((*one.q, *one.qd), rel=1e-12, abs=1e-12)


def test_parameters_per_run_reach_each_run():
    base = _paper_plant()
    runs = 3
    arm = base.arm
    per_run = type(arm)(arm.p1 + np.array([0.0, 0.5, 1.0]), arm.p2, arm.p3,
                        arm.link1_length, arm.link2_length)
    plant = _paper_plant(arm=per_run,
                         coulomb_friction=(np.array([0.0, 5.0, 50.0]), np.ones(runs)),
                         tip_force=(np.array([0.0, 0.0, 20.0]), np.zeros(runs)))
    start = ArmState((np.full(runs, 0.3), np.full(runs, 1.2)),
                     (np.zeros(runs), np.full(runs, 0.5)))
    state, _ = compiled.CompiledDynamics(runs).step(plant, start, (10.0, 1.0), 1e-3)
    array_state, _ = dynamics.step(plant, start, (np.full(runs, 10.0), np.full(runs, 1.0)),
                                   1e-3, ARRAY)
    np.testing.assert_allclose(state.qd[0], array_state.qd[0], rtol=1e-12, atol=1e-15)
    assert state.qd[0][2] == 0.0  # 50 N m of friction holds joint 1 against 10 N m
    assert len(set(state.qd[0].tolist())) == runs  # every run its own arm


def test_a_compiled_sweep_equals_the_numpy_sweep_with_stick_slip_and_disturbances():
    values = parameters.graph_values(overrides={'tip_disturbance_profile': 'sinusoid',
                                                'tip_disturbance_frequency': 3.0})
    runs = 6
    plant = {'friction_scale': np.linspace(0.0, 4.0, runs),
             'payload_mass': np.linspace(0.0, 2.0, runs),
             'tip_disturbance_force': np.linspace(0.0, 20.0, runs)}
    fast = sweep(values, 'chattering_free_smc', {}, plant=plant, compiled=True)
    slow = sweep(values, 'chattering_free_smc', {}, plant=plant, compiled=False)
    for name in ('rms_error', 'max_error', 'torque_variation'):
        np.testing.assert_allclose(getattr(fast, name), getattr(slow, name), rtol=1e-9)
    assert len(set(fast.rms_error.tolist())) == runs


def test_compiled_dynamics_without_numba_is_refused_by_name(monkeypatch):
    monkeypatch.setattr(compiled, 'available', lambda: False)
    values = parameters.graph_values()
    with pytest.raises(ValueError, match='numba'):
        sweep(values, 'chattering_free_smc', {'update_gain': np.ones((1, 2))}, compiled=True)
    with pytest.raises(ValueError, match='--dynamics compiled needs numba'):
        sweep_cli._compiled('compiled')
    assert sweep_cli._compiled(None) is False  # numpy, without a word


def test_the_cache_folder_changes_with_any_compiled_source(tmp_path, monkeypatch):
    from scara_smc.sim import numba_kernel
    monkeypatch.setenv('NUMBA_CACHE_DIR', str(tmp_path))
    copies = []
    for i, source in enumerate(numba_kernel.COMPILED_SOURCES):
        copy = tmp_path / f'{i}.py'
        copy.write_bytes(source.read_bytes())
        copies.append(copy)
    folder = numba_kernel.cache_directory(copies)
    assert folder.parent == tmp_path
    assert folder == numba_kernel.cache_directory(numba_kernel.COMPILED_SOURCES)
    for copy in copies:
        original = copy.read_bytes()
        copy.write_bytes(original + b'\n# edited\n')
        assert numba_kernel.cache_directory(copies) != folder, copy
        copy.write_bytes(original)
