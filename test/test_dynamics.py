"""Forward dynamics: energy, friction stick-slip, saturation and integration order."""
import dataclasses

import numpy as np
import pytest

from scara_smc.core import arm as model
from scara_smc.core import dynamics
from scara_smc.core.dynamics import ArmState
from scara_smc.params import build, parameters
from scara_smc.params.node_parameters import typed


@pytest.fixture(scope='module')
def plant():
    return build.plant_parameters(typed('plant', parameters.node_values('plant')))


@pytest.fixture(scope='module')
def frictionless(plant):
    return dataclasses.replace(plant, coulomb_friction=(0.0, 0.0))


def run(plant, state, torque, seconds, period=0.001):
    for _ in range(round(seconds / period)):
        state, _ = dynamics.step(plant, state, torque, period)
    return state


def test_frictionless_unforced_arm_conserves_kinetic_energy(frictionless):
    state = ArmState((0.3, 1.2), (2.0, -3.0))
    energy = model.kinetic_energy(frictionless.arm, state.q, state.qd)
    energies = []
    for _ in range(2000):  # 2 s at 1 ms
        state, _ = dynamics.step(frictionless, state, (0.0, 0.0), 0.001)
        energies.append(model.kinetic_energy(frictionless.arm, state.q, state.qd))
    assert max(abs(e - energy) for e in energies) / energy < 1e-6
    assert state.q[1] != pytest.approx(1.2, abs=0.1)  # the elbow really moved


def test_rk4_is_fourth_order(frictionless):
    start = ArmState((0.3, 1.2), (2.0, -3.0))
    torque = (4.0, -1.0)

    def final(substeps):
        p = dataclasses.replace(frictionless, substeps=substeps)
        return np.array(run(p, start, torque, 0.2).q)

    reference = final(64)
    coarse, fine = np.linalg.norm(final(1) - reference), np.linalg.norm(final(2) - reference)
    assert 10.0 < coarse / fine < 22.0  # 2^4 = 16 for a fourth-order method


def test_torque_below_friction_leaves_the_arm_stuck(plant):
    start = ArmState((0.5, 1.0), (0.0, 0.0))
    f1, f2 = plant.coulomb_friction
    state = run(plant, start, (0.5 * f1, -0.5 * f2), 0.2)
    assert state == start


def test_torque_above_friction_breaks_away_in_its_direction(plant):
    start = ArmState((0.5, 1.0), (0.0, 0.0))
    f1, _ = plant.coulomb_friction
    # joint 1 pushed well past friction; joint 2 unforced but dragged by the coupling
    state = run(plant, start, (3.0 * f1, 0.0), 0.05)
    assert state.qd[0] > 0.0 and state.q[0] > start.q[0]


def test_sliding_joint_decelerates_at_the_friction_rate_then_stays_stopped(plant):
    # elbow alone spinning, base held by its friction: the elbow stops after qd M22 / f2
    start = ArmState((0.0, 1.0), (0.0, 0.5))
    state = start
    stopped_at = None
    for k in range(1, 2001):
        state, _ = dynamics.step(plant, state, (0.0, 0.0), 0.001)
        if stopped_at is None and state.qd == (0.0, 0.0):
            stopped_at = k * 0.001
        if stopped_at is not None:
            assert state.qd == (0.0, 0.0)
    # decelerating torque is friction plus coupling; the coupling is small at these speeds
    m22 = plant.arm.p2
    expected = 0.5 * m22 / plant.coulomb_friction[1]
    assert stopped_at == pytest.approx(expected, rel=0.2)


def test_friction_only_removes_energy(plant):
    state = ArmState((0.2, 0.8), (1.5, -2.0))
    energy = model.kinetic_energy(plant.arm, state.q, state.qd)
    for _ in range(3000):  # the base stops within about M11 qd1 / f1 = 1.6 s
        state, _ = dynamics.step(plant, state, (0.0, 0.0), 0.001)
        new_energy = model.kinetic_energy(plant.arm, state.q, state.qd)
        assert new_energy <= energy + 1e-12
        energy = new_energy
    assert energy == 0.0


@pytest.mark.parametrize('command', [(1e4, -1e4), (-300.0, 50.0), (100.0, 10.0)])
def test_applied_torque_is_saturated_at_the_limits(plant, command):
    _, applied = dynamics.step(plant, ArmState((0.0, 1.0), (0.0, 0.0)), command, 0.001)
    limits = plant.torque_limits
    assert all(abs(a) <= lim for a, lim in zip(applied, limits))
    assert applied == tuple(max(-lim, min(lim, c)) for c, lim in zip(command, limits))


def test_tip_force_pushes_the_tip_along_the_force(frictionless):
    pushed = dataclasses.replace(frictionless, tip_force=(0.0, 20.0))  # held force
    start = ArmState((0.3, 1.4), (0.0, 0.0))
    y0 = model.forward_kinematics(pushed.arm, start.q)[1]
    state = run(pushed, start, (0.0, 0.0), 0.02)
    assert model.forward_kinematics(pushed.arm, state.q)[1] > y0 + 1e-4
