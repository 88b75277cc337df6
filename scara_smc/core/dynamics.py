"""Forward dynamics of the arm with Coulomb friction, amplifier saturation and a held torque.

The plant solves eq. (18), ``M(q) q'' + c(q, q') + f(q') = tau + J^T F_ext``, over one servo
period with the torque command held constant (zero-order hold), as the DSP's D/A converters
and the torque amplifiers did.

Friction model (stick-slip, Coulomb, no viscous term)
-----------------------------------------------------
Each joint is either *sliding* (q_i' != 0), with friction torque ``f_i sign(q_i')`` opposing
its motion, or *at rest* (q_i' == 0 exactly). For joints at rest the friction torque is
set-valued, ``|phi_i| <= f_i``, and is found by complementarity: the joint stays stuck
(q_i'' = 0) if the torque needed to hold it is within ``f_i``; otherwise it breaks away with
``phi_i = f_i sign(q_i'')``. With two joints the candidate modes (stick, slide +, slide -) are
enumerated and the consistent one is kept; because M is positive definite this is the unique
solution of the friction problem.

Integration: classical RK4 with ``substeps`` equal sub-steps per period. The friction modes
are decided at the start of each sub-step and frozen inside it (a stuck joint keeps q_i' = 0,
q_i'' = 0). When a sliding joint's velocity changes sign within a sub-step, its velocity is set
to exactly zero at the end of that sub-step and the next sub-step decides between stick and
slip: reversal events are resolved to within one sub-step (period / substeps). A frictionless
joint (f_i = 0) is never clamped, so the frictionless arm is integrated by plain RK4.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from scara_smc.core.arm import (
    ArmParameters, Vec2, coriolis_centrifugal_from_trig, jacobian_from_trig, joint_torque,
    mass_matrix_from_trig)

STICK, SLIDE_POSITIVE, SLIDE_NEGATIVE = 0, 1, -1


@dataclass(frozen=True)
class PlantParameters:
    """The physical arm as the plant integrates it.

    arm: the true inertial and geometric parameters.
    coulomb_friction: (f1, f2) Coulomb friction torques, N m, >= 0.
    torque_limits: (tau1_max, tau2_max) amplifier saturation, N m, > 0.
    substeps: RK4 sub-steps per servo period, >= 1.
    tip_force: external force applied to the tip by the environment, N (base_link frame).
    """

    arm: ArmParameters
    coulomb_friction: Vec2
    torque_limits: Vec2
    substeps: int
    tip_force: Vec2 = (0.0, 0.0)

    def __post_init__(self) -> None:
        if min(self.coulomb_friction) < 0.0:
            raise ValueError(f"parameter 'coulomb_friction' = {list(self.coulomb_friction)}: must be >= 0 N m")
        if min(self.torque_limits) <= 0.0:
            raise ValueError(f"parameter 'torque_limits' = {list(self.torque_limits)}: must be > 0 N m")
        if self.substeps < 1:
            raise ValueError(f"parameter 'integration_substeps' = {self.substeps}: must be >= 1")


@dataclass(frozen=True)
class ArmState:
    """Joint angles q (rad) and velocities qd (rad/s)."""

    q: Vec2
    qd: Vec2


def saturate(torque: Vec2, limits: Vec2) -> Vec2:
    """Clamp each joint torque to [-limit, +limit] (amplifier saturation), N m."""
    return (min(max(torque[0], -limits[0]), limits[0]),
            min(max(torque[1], -limits[1]), limits[1]))


def _free_torque(plant: PlantParameters, tau: Vec2, q1, q2, qd1, qd2):
    """Torque b = tau + J^T F_ext - c(q, q') available to accelerate the joints, N m."""
    cc1, cc2 = coriolis_centrifugal_from_trig(plant.arm, math.sin(q2), qd1, qd2)
    b1, b2 = tau[0] - cc1, tau[1] - cc2
    fx, fy = plant.tip_force
    if fx or fy:
        q12 = q1 + q2
        jac = jacobian_from_trig(plant.arm, math.cos(q1), math.sin(q1), math.cos(q12),
                                 math.sin(q12))
        e1, e2 = joint_torque(jac, plant.tip_force)
        b1, b2 = b1 + e1, b2 + e2
    return b1, b2


def _accelerations(m, b1, b2, f1, f2, mode1, mode2):
    """Joint accelerations and friction torques for fixed friction modes.

    A sliding joint (mode +-1) carries friction f_i * mode; a stuck joint (mode 0) has zero
    acceleration and carries whatever torque holds it. Returns (qdd1, qdd2, phi1, phi2).
    """
    m11, m12, m21, m22 = m
    if mode1 and mode2:
        r1, r2 = b1 - f1 * mode1, b2 - f2 * mode2
        det = m11 * m22 - m12 * m21
        return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m21 * r1) / det, f1 * mode1, f2 * mode2
    if mode2:
        qdd2 = (b2 - f2 * mode2) / m22
        return 0.0, qdd2, b1 - m12 * qdd2, f2 * mode2
    if mode1:
        qdd1 = (b1 - f1 * mode1) / m11
        return qdd1, 0.0, f1 * mode1, b2 - m21 * qdd1
    return 0.0, 0.0, b1, b2


_REST_CANDIDATES = (STICK, SLIDE_POSITIVE, SLIDE_NEGATIVE)


def friction_modes(plant: PlantParameters, state: ArmState, tau: Vec2) -> tuple[int, int]:
    """Friction mode of each joint at ``state`` under torque ``tau`` (see module docstring).

    Sliding joints keep the sign of their velocity. Joints at rest take the consistent mode of
    the complementarity problem; a frictionless joint at rest slides (its friction is zero).
    """
    f1, f2 = plant.coulomb_friction
    qd1, qd2 = state.qd
    modes = [_sliding_mode(qd1), _sliding_mode(qd2)]
    resting = [i for i, (qd, f) in enumerate(((qd1, f1), (qd2, f2))) if qd == 0.0 and f > 0.0]
    for i, (qd, f) in enumerate(((qd1, f1), (qd2, f2))):
        if qd == 0.0 and f == 0.0:
            modes[i] = SLIDE_POSITIVE
    if not resting:
        return modes[0], modes[1]
    q1, q2 = state.q
    m = mass_matrix_from_trig(plant.arm, math.cos(q2))
    b1, b2 = _free_torque(plant, tau, q1, q2, qd1, qd2)
    best, best_violation = None, math.inf
    for choice in itertools.product(_REST_CANDIDATES, repeat=len(resting)):
        for i, mode in zip(resting, choice):
            modes[i] = mode
        qdd1, qdd2, phi1, phi2 = _accelerations(m, b1, b2, f1, f2, modes[0], modes[1])
        violation = 0.0
        for i, qdd, phi, f in ((0, qdd1, phi1, f1), (1, qdd2, phi2, f2)):
            if i in resting:
                mode = modes[i]
                violation += max(abs(phi) - f, 0.0) if mode == STICK else max(-mode * qdd, 0.0)
        if violation == 0.0:
            return modes[0], modes[1]
        if violation < best_violation:
            best, best_violation = (modes[0], modes[1]), violation
    return best  # only reached through rounding at an exact stick/slip boundary


def _sliding_mode(velocity: float) -> int:
    return SLIDE_POSITIVE if velocity > 0.0 else SLIDE_NEGATIVE if velocity < 0.0 else STICK


def joint_accelerations(plant: PlantParameters, state: ArmState, tau: Vec2,
                        modes: tuple[int, int] | None = None) -> Vec2:
    """q'' from eq. (22), q'' = M^-1 (tau + J^T F_ext - c - f), with the given friction modes.

    Without ``modes`` they are decided by friction_modes().
    """
    if modes is None:
        modes = friction_modes(plant, state, tau)
    return _derivative(plant, tau, modes, *state.q, *state.qd)


def _derivative(plant, tau, modes, q1, q2, qd1, qd2):
    m = mass_matrix_from_trig(plant.arm, math.cos(q2))
    b1, b2 = _free_torque(plant, tau, q1, q2, qd1, qd2)
    f1, f2 = plant.coulomb_friction
    qdd1, qdd2, _, _ = _accelerations(m, b1, b2, f1, f2, modes[0], modes[1])
    return qdd1, qdd2


def rk4_substep(plant: PlantParameters, state: ArmState, tau: Vec2, h: float) -> ArmState:
    """One RK4 sub-step of length h (s) with frozen friction modes and reversal clamping."""
    modes = friction_modes(plant, state, tau)
    q1, q2 = state.q
    v1, v2 = state.qd
    a1, a2 = _derivative(plant, tau, modes, q1, q2, v1, v2)
    hh = 0.5 * h
    b_v1, b_v2 = v1 + hh * a1, v2 + hh * a2
    b_a1, b_a2 = _derivative(plant, tau, modes, q1 + hh * v1, q2 + hh * v2, b_v1, b_v2)
    c_v1, c_v2 = v1 + hh * b_a1, v2 + hh * b_a2
    c_a1, c_a2 = _derivative(plant, tau, modes, q1 + hh * b_v1, q2 + hh * b_v2, c_v1, c_v2)
    d_v1, d_v2 = v1 + h * c_a1, v2 + h * c_a2
    d_a1, d_a2 = _derivative(plant, tau, modes, q1 + h * c_v1, q2 + h * c_v2, d_v1, d_v2)
    sixth = h / 6.0
    new_q1 = q1 + sixth * (v1 + 2.0 * b_v1 + 2.0 * c_v1 + d_v1)
    new_q2 = q2 + sixth * (v2 + 2.0 * b_v2 + 2.0 * c_v2 + d_v2)
    new_v1 = v1 + sixth * (a1 + 2.0 * b_a1 + 2.0 * c_a1 + d_a1)
    new_v2 = v2 + sixth * (a2 + 2.0 * b_a2 + 2.0 * c_a2 + d_a2)
    f1, f2 = plant.coulomb_friction
    if modes[0] == STICK or (f1 > 0.0 and new_v1 * modes[0] < 0.0):
        new_v1 = 0.0
    if modes[1] == STICK or (f2 > 0.0 and new_v2 * modes[1] < 0.0):
        new_v2 = 0.0
    return ArmState((new_q1, new_q2), (new_v1, new_v2))


def step(plant: PlantParameters, state: ArmState, torque_command: Vec2,
         duration: float) -> tuple[ArmState, Vec2]:
    """Advance the arm by ``duration`` seconds under a held, saturated torque command.

    Returns the new state and the torque actually applied (the saturated command), N m.
    """
    tau = saturate(torque_command, plant.torque_limits)
    h = duration / plant.substeps
    for _ in range(plant.substeps):
        state = rk4_substep(plant, state, tau, h)
    return state, tau
