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
from typing import Any

import numpy as np

from scara_smc.core.arithmetic import SCALAR
from scara_smc.core.arm import (
    ArmParameters,
    Vec2,
    coriolis_centrifugal_from_trig,
    jacobian_from_trig,
    joint_torque,
    mass_matrix_from_trig,
)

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
        # (np.any: the parameters may be arrays, one element per arm of a sweep)
        if np.any(np.asarray(self.coulomb_friction) < 0.0):
            raise ValueError(f'coulomb_friction {list(self.coulomb_friction)}: must be >= 0 N m')
        if np.any(np.asarray(self.torque_limits) <= 0.0):
            raise ValueError(f'torque_limits {list(self.torque_limits)}: must be > 0 N m')
        if self.substeps < 1:
            raise ValueError(f'substeps {self.substeps}: must be >= 1')


@dataclass(frozen=True)
class ArmState:
    """Joint angles q (rad) and velocities qd (rad/s): floats for one arm, arrays (one
    element per run) in a sweep."""

    q: tuple[Any, Any]
    qd: tuple[Any, Any]


def _free_torque(ops, plant: PlantParameters, tau1, tau2, q1, q2, sin_q2, qd1, qd2):
    """Torque b = tau + J^T F_ext - c(q, q') available to accelerate the joints, N m."""
    cc1, cc2 = coriolis_centrifugal_from_trig(plant.arm, sin_q2, qd1, qd2)
    b1, b2 = tau1 - cc1, tau2 - cc2
    if ops.any(plant.tip_force[0]) or ops.any(plant.tip_force[1]):
        q12 = q1 + q2
        jac = jacobian_from_trig(plant.arm, ops.cos(q1), ops.sin(q1), ops.cos(q12),
                                 ops.sin(q12))
        e1, e2 = joint_torque(jac, plant.tip_force)
        b1, b2 = b1 + e1, b2 + e2
    return b1, b2


def _accelerations(m, b1, b2, f1, f2, mode1, mode2):
    """Joint accelerations and friction torques for fixed friction modes.

    A sliding joint (mode +-1) carries friction f_i * mode; a stuck joint (mode 0) has zero
    acceleration and carries whatever torque holds it. With s_i = |mode_i| the system solved
    is [[s1 m11 + 1 - s1, s1 s2 m12], [s1 s2 m21, s2 m22 + 1 - s2]] q'' = [s1 r1, s2 r2],
    r_i = b_i - f_i mode_i: M q'' = r when both slide, q_i'' = 0 for a stuck joint. Arithmetic
    only, so it serves floats and arrays alike. Returns (qdd1, qdd2, phi1, phi2).
    """
    m11, m12, m21, m22 = m
    s1, s2 = mode1 * mode1, mode2 * mode2
    r1, r2 = s1 * (b1 - f1 * mode1), s2 * (b2 - f2 * mode2)
    a11, a22 = s1 * m11 + (1 - s1), s2 * m22 + (1 - s2)
    a12, a21 = s1 * s2 * m12, s1 * s2 * m21
    det = a11 * a22 - a12 * a21
    qdd1 = (a22 * r1 - a12 * r2) / det
    qdd2 = (a11 * r2 - a21 * r1) / det
    phi1 = s1 * f1 * mode1 + (1 - s1) * (b1 - m11 * qdd1 - m12 * qdd2)
    phi2 = s2 * f2 * mode2 + (1 - s2) * (b2 - m21 * qdd1 - m22 * qdd2)
    return qdd1, qdd2, phi1, phi2


_REST_CANDIDATES = tuple(itertools.product((STICK, SLIDE_POSITIVE, SLIDE_NEGATIVE), repeat=2))


def _violation(ops, mode, qdd, phi, f):
    """How far a resting joint's candidate mode is from consistent (0: consistent)."""
    return ops.where(mode == STICK, ops.maximum(ops.abs(phi) - f, 0.0),
                     ops.maximum(-mode * qdd, 0.0))


def _modes(ops, plant: PlantParameters, tau1, tau2, q1, q2, elbow, v1, v2):
    """Friction mode of each joint (floats or arrays of arms), see the module docstring:
    sliding joints keep the sign of their velocity; joints at rest take the consistent mode
    of the complementarity problem; a frictionless joint at rest slides. ``elbow``:
    (cos q2, sin q2)."""
    if ops.one_arm and v1 != 0.0 and v2 != 0.0:  # the common case of the servo loop
        return ops.sign(v1), ops.sign(v2)
    f1, f2 = plant.coulomb_friction
    mode1, mode2 = ops.sign(v1), ops.sign(v2)
    rest1, rest2 = (v1 == 0.0) & (f1 > 0.0), (v2 == 0.0) & (f2 > 0.0)
    # a frictionless joint at rest just slides: its friction is zero either way
    mode1 = ops.where((v1 == 0.0) & (f1 == 0.0), SLIDE_POSITIVE, mode1)
    mode2 = ops.where((v2 == 0.0) & (f2 == 0.0), SLIDE_POSITIVE, mode2)
    if not ops.any(rest1 | rest2):
        return mode1, mode2
    m = mass_matrix_from_trig(plant.arm, elbow[0])
    b1, b2 = _free_torque(ops, plant, tau1, tau2, q1, q2, elbow[1], v1, v2)
    chosen1, chosen2, best = mode1, mode2, math.inf
    for c1, c2 in _REST_CANDIDATES:
        k1, k2 = ops.where(rest1, c1, mode1), ops.where(rest2, c2, mode2)
        qdd1, qdd2, phi1, phi2 = _accelerations(m, b1, b2, f1, f2, k1, k2)
        violation = (ops.where(rest1, _violation(ops, k1, qdd1, phi1, f1), 0.0)
                     + ops.where(rest2, _violation(ops, k2, qdd2, phi2, f2), 0.0))
        better = violation < best  # the first consistent candidate wins
        chosen1, chosen2 = ops.where(better, k1, chosen1), ops.where(better, k2, chosen2)
        best = ops.where(better, violation, best)
        if not ops.any(best > 0.0):
            break
    return chosen1, chosen2  # a residual violation only comes from rounding at a boundary


def _derivative(ops, plant, tau1, tau2, mode1, mode2, q1, q2, elbow, qd1, qd2):
    """(q1'', q2'') for frozen friction modes; ``elbow``: (cos q2, sin q2)."""
    cos_q2, sin_q2 = elbow
    m = mass_matrix_from_trig(plant.arm, cos_q2)
    b1, b2 = _free_torque(ops, plant, tau1, tau2, q1, q2, sin_q2, qd1, qd2)
    f1, f2 = plant.coulomb_friction
    qdd1, qdd2, _, _ = _accelerations(m, b1, b2, f1, f2, mode1, mode2)
    return qdd1, qdd2


def _rk4(ops, plant, tau1, tau2, q1, q2, v1, v2, h):
    """One RK4 sub-step with frozen friction modes and reversal clamping (floats or arrays).

    The elbow's cos and sin at the later stages come from those at the sub-step's start
    (``ops.shifted_trig``): the stages lie within h q2' of it."""
    elbow = (ops.cos(q2), ops.sin(q2))
    mode1, mode2 = _modes(ops, plant, tau1, tau2, q1, q2, elbow, v1, v2)
    f = (ops, plant, tau1, tau2, mode1, mode2)
    a1, a2 = _derivative(*f, q1, q2, elbow, v1, v2)
    hh = 0.5 * h
    b_v1, b_v2 = v1 + hh * a1, v2 + hh * a2
    b_q2 = q2 + hh * v2
    b_a1, b_a2 = _derivative(*f, q1 + hh * v1, b_q2, ops.shifted_trig(elbow, q2, b_q2),
                             b_v1, b_v2)
    c_v1, c_v2 = v1 + hh * b_a1, v2 + hh * b_a2
    c_q2 = q2 + hh * b_v2
    c_a1, c_a2 = _derivative(*f, q1 + hh * b_v1, c_q2, ops.shifted_trig(elbow, q2, c_q2),
                             c_v1, c_v2)
    d_v1, d_v2 = v1 + h * c_a1, v2 + h * c_a2
    d_q2 = q2 + h * c_v2
    d_a1, d_a2 = _derivative(*f, q1 + h * c_v1, d_q2, ops.shifted_trig(elbow, q2, d_q2),
                             d_v1, d_v2)
    sixth = h / 6.0
    new_q1 = q1 + sixth * (v1 + 2.0 * b_v1 + 2.0 * c_v1 + d_v1)
    new_q2 = q2 + sixth * (v2 + 2.0 * b_v2 + 2.0 * c_v2 + d_v2)
    new_v1 = v1 + sixth * (a1 + 2.0 * b_a1 + 2.0 * c_a1 + d_a1)
    new_v2 = v2 + sixth * (a2 + 2.0 * b_a2 + 2.0 * c_a2 + d_a2)
    f1, f2 = plant.coulomb_friction
    new_v1 = ops.where((mode1 == STICK) | ((f1 > 0.0) & (new_v1 * mode1 < 0.0)), 0.0, new_v1)
    new_v2 = ops.where((mode2 == STICK) | ((f2 > 0.0) & (new_v2 * mode2 < 0.0)), 0.0, new_v2)
    return new_q1, new_q2, new_v1, new_v2


def advance_joints(ops, plant: PlantParameters, torque1, torque2, q1, q2, v1, v2,
                   duration):
    """``step`` on the joints' values: (q1, q2, v1, v2, tau1, tau2) after ``duration`` s."""
    lim1, lim2 = plant.torque_limits
    tau1 = ops.clip(torque1, -lim1, lim1)
    tau2 = ops.clip(torque2, -lim2, lim2)
    h = duration / plant.substeps
    for _ in range(plant.substeps):
        q1, q2, v1, v2 = _rk4(ops, plant, tau1, tau2, q1, q2, v1, v2, h)
    return q1, q2, v1, v2, tau1, tau2


def step(plant: PlantParameters, state: ArmState, torque_command: Vec2, duration: float,
         ops=SCALAR) -> tuple[ArmState, Vec2]:
    """Advance the arm by ``duration`` seconds under a held, saturated torque command.

    Returns the new state and the torque actually applied (the saturated command), N m.
    ``ops``: SCALAR for one arm (floats), ARRAY for many stepped together (every angle,
    velocity and torque an array with one element per arm).
    """
    (q1, q2), (v1, v2) = state.q, state.qd
    q1, q2, v1, v2, tau1, tau2 = advance_joints(ops, plant, torque_command[0],
                                                torque_command[1], q1, q2, v1, v2, duration)
    return ArmState((q1, q2), (v1, v2)), (tau1, tau2)
