"""Two-link direct-drive SCARA arm: kinematics and rigid-body dynamics.

Equation numbers refer to Erbatur, Sabanovic and Kaynak, "Robot Trajectory Control in
Cartesian Space with Sliding Modes" (1996). The arm moves in the horizontal plane, so there is
no gravity term.

Conventions (SI units throughout):

* ``q = (q1, q2)`` joint angles in rad, ``qd`` joint velocities in rad/s; ``q1`` is the base
  joint, ``q2`` the elbow, measured relative to link 1.
* Cartesian points and vectors ``(x, y)`` in metres in the ``base_link`` frame.
* 2-vectors are tuples ``(a, b)``; 2x2 matrices are row-major 4-tuples
  ``(m11, m12, m21, m22)``. Plain floats are used on purpose: for 2x2 algebra they are an order
  of magnitude faster than numpy in the 1 ms servo loop.

The *_from_trig functions take cosines and sines instead of angles and use arithmetic only,
so they accept numpy arrays as well as floats (for runs stepped together in arrays).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from scara_smc.core.arithmetic import SCALAR

Vec2 = tuple[float, float]
Mat2 = tuple[float, float, float, float]
# one arm's floats, or arrays of many arms' (element-wise, with core.arithmetic.ARRAY)
Real = TypeVar('Real', float, np.ndarray)


class UnreachableError(ValueError):
    """A Cartesian point lies outside the arm's reachable annulus."""


@dataclass(frozen=True)
class ArmParameters:
    """Inertial and geometric parameters of the arm.

    ``p1``, ``p2``, ``p3`` (kg m^2) are the lumped inertia parameters of eq. (38);
    ``link1_length`` and ``link2_length`` are L1 and L2 in metres.
    """

    p1: float
    p2: float
    p3: float
    link1_length: float
    link2_length: float

    def __post_init__(self) -> None:
        # M(q) is positive definite for every q2 iff p1 > p2 > 0 and p2 (p1 - p2) > p3^2
        # (its determinant is p2 (p1 - p2) - p3^2 cos^2 q2 and its trace is positive).
        # (np.all: the parameters may be arrays, one element per arm of a sweep)
        p1, p2, p3 = self.p1, self.p2, self.p3
        if not np.all((p2 > 0.0) & (p1 > p2) & (p2 * (p1 - p2) > p3 ** 2)):
            raise ValueError(
                f'p1 = {p1}, p2 = {p2}, p3 = {p3}: the mass matrix must be positive definite '
                'for every q2, which needs p1 > p2 > 0 and p2 (p1 - p2) > p3^2')
        if not (self.link1_length > 0.0 and self.link2_length > 0.0):
            raise ValueError(f'link lengths {self.link1_length}, {self.link2_length}: both '
                             'must be > 0 m')

    @property
    def reach_min(self) -> float:
        """Inner radius |L1 - L2| of the reachable annulus, m (elbow at q2 = pi)."""
        return abs(self.link1_length - self.link2_length)

    @property
    def reach_max(self) -> float:
        """Outer radius L1 + L2 of the reachable annulus, m (elbow at q2 = 0)."""
        return self.link1_length + self.link2_length


def with_tip_payload(arm: ArmParameters, mass: float) -> ArmParameters:
    """The arm carrying a point mass ``mass`` (kg) at the tip.

    The mass adds m |x|^2 = m (L1^2 + L2^2 + 2 L1 L2 cos q2) to M11 and m (L2^2 + L1 L2 cos q2)
    to M12, m L2^2 to M22, hence p1 += m (L1^2 + L2^2), p2 += m L2^2, p3 += m L1 L2.
    """
    a, b = arm.link1_length, arm.link2_length
    return ArmParameters(arm.p1 + mass * (a * a + b * b), arm.p2 + mass * b * b,
                         arm.p3 + mass * a * b, a, b)


# --- joint-space dynamics ---------------------------------------------------------------

def mass_matrix_from_trig(arm: ArmParameters, cos_q2):
    """Inertia matrix M(q) of eq. (38) as (m11, m12, m21, m22)::

        M = [[p1 + 2 p3 cos q2,  p2 + p3 cos q2],
             [p2 + p3 cos q2,    p2            ]]
    """
    m12 = arm.p2 + arm.p3 * cos_q2
    return (arm.p1 + 2.0 * arm.p3 * cos_q2, m12, m12, arm.p2)


def mass_matrix(arm: ArmParameters, q: Vec2) -> Mat2:
    """M(q) of eq. (38); depends on q2 only."""
    return mass_matrix_from_trig(arm, math.cos(q[1]))


def coriolis_centrifugal_from_trig(arm: ArmParameters, sin_q2, qd1, qd2):
    """Velocity-product torques of eq. (39) without friction, N m::

        c1 = -p3 sin q2 (2 q1' q2' + q2'^2)
        c2 =  p3 sin q2 q1'^2
    """
    k = arm.p3 * sin_q2
    return (-k * (2.0 * qd1 * qd2 + qd2 * qd2), k * qd1 * qd1)


def coriolis_centrifugal(arm: ArmParameters, q: Vec2, qd: Vec2) -> Vec2:
    """c(q, q') of eq. (39); h = c + friction."""
    return coriolis_centrifugal_from_trig(arm, math.sin(q[1]), qd[0], qd[1])


def kinetic_energy(arm: ArmParameters, q: Vec2, qd: Vec2) -> float:
    """Kinetic energy q'^T M(q) q' / 2, J."""
    m11, m12, _, m22 = mass_matrix(arm, q)
    return 0.5 * (m11 * qd[0] * qd[0] + 2.0 * m12 * qd[0] * qd[1] + m22 * qd[1] * qd[1])


# --- kinematics --------------------------------------------------------------------------

def forward_kinematics_from_trig(arm: ArmParameters, c1, s1, c12, s12):
    """Tip position of eq. (47): x = L1 c1 + L2 c12, y = L1 s1 + L2 s12."""
    return (arm.link1_length * c1 + arm.link2_length * c12,
            arm.link1_length * s1 + arm.link2_length * s12)


def jacobian_from_trig(arm: ArmParameters, c1, s1, c12, s12):
    """Manipulator Jacobian of eq. (48), dx = J dq::

        J = [[-L1 s1 - L2 s12, -L2 s12],
             [ L1 c1 + L2 c12,  L2 c12]]
    """
    a, b = arm.link1_length, arm.link2_length
    return (-a * s1 - b * s12, -b * s12, a * c1 + b * c12, b * c12)


def joint_trig(q: tuple[Real, Real], ops=SCALAR) -> tuple[Real, Real, Real, Real]:
    """(cos q1, sin q1, cos(q1 + q2), sin(q1 + q2)), the terms of eqs. (47)-(48). ``ops``:
    SCALAR for one arm's angles (floats), ARRAY for arrays of them (core.arithmetic)."""
    q12 = q[0] + q[1]
    return ops.cos(q[0]), ops.sin(q[0]), ops.cos(q12), ops.sin(q12)


def forward_kinematics(arm: ArmParameters, q: tuple[Real, Real], ops=SCALAR
                       ) -> tuple[Real, Real]:
    """Tip position x = f(q) of eqs. (20) and (47), m; ``ops`` as for joint_trig."""
    return forward_kinematics_from_trig(arm, *joint_trig(q, ops))


def jacobian(arm: ArmParameters, q: tuple[Real, Real], ops=SCALAR
             ) -> tuple[Real, Real, Real, Real]:
    """J(q) of eq. (48); ``ops`` as for joint_trig."""
    return jacobian_from_trig(arm, *joint_trig(q, ops))


def jacobian_rate_times_velocity_from_trig(arm: ArmParameters, c1, s1, c12, s12, qd1, qd2):
    """J'(q, q') q', the velocity-product part of the tip acceleration x'' = J q'' + J' q', m/s^2::

        J' q' = -[L1 c1 q1'^2 + L2 c12 (q1' + q2')^2,  L1 s1 q1'^2 + L2 s12 (q1' + q2')^2]
    """
    w1, w12 = qd1 * qd1, (qd1 + qd2) * (qd1 + qd2)
    a, b = arm.link1_length, arm.link2_length
    return (-(a * c1 * w1 + b * c12 * w12), -(a * s1 * w1 + b * s12 * w12))


def jacobian_rate_times_velocity(arm: ArmParameters, q: Vec2, qd: Vec2) -> Vec2:
    """J'(q, q') q' (jacobian_rate_times_velocity_from_trig), m/s^2."""
    return jacobian_rate_times_velocity_from_trig(arm, *joint_trig(q), qd[0], qd[1])


def elbow_trig(c1, s1, c12, s12):
    """(cos q2, sin q2) from the terms of joint_trig: q2 = (q1 + q2) - q1."""
    return c12 * c1 + s12 * s1, s12 * c1 - c12 * s1


def tip_velocity(jac: Mat2, qd: Vec2) -> Vec2:
    """Tip velocity x' = J q' of eq. (20), m/s."""
    return (jac[0] * qd[0] + jac[1] * qd[1], jac[2] * qd[0] + jac[3] * qd[1])


def joint_torque(jac: Mat2, force: Vec2) -> Vec2:
    """Joint torques tau = J^T F of eq. (26) for a tip force F (N), N m."""
    return (jac[0] * force[0] + jac[2] * force[1], jac[1] * force[0] + jac[3] * force[1])


def inverse_kinematics(arm: ArmParameters, point: Vec2, elbow_sign: int = 1) -> Vec2:
    """Joint angles placing the tip at ``point``.

    ``elbow_sign`` = +1 picks the branch with q2 in [0, pi], -1 the branch with q2 in [-pi, 0].
    Raises UnreachableError when the point lies outside |L1 - L2| <= r <= L1 + L2.
    """
    if elbow_sign not in (1, -1):
        raise ValueError(f'elbow_sign {elbow_sign}: must be +1 or -1')
    a, b = arm.link1_length, arm.link2_length
    x, y = point
    cos_q2 = (x * x + y * y - a * a - b * b) / (2.0 * a * b)
    if not -1.0 <= cos_q2 <= 1.0:
        raise UnreachableError(
            f'point ({x:.4f}, {y:.4f}) m at radius {math.hypot(x, y):.4f} m is outside the '
            f'reachable annulus [{arm.reach_min:.4f}, {arm.reach_max:.4f}] m')
    sin_q2 = elbow_sign * math.sqrt(1.0 - cos_q2 * cos_q2)
    q2 = math.atan2(sin_q2, cos_q2)
    q1 = math.atan2(y, x) - math.atan2(b * sin_q2, a + b * cos_q2)
    return (math.atan2(math.sin(q1), math.cos(q1)), q2)


# --- small 2x2 algebra ------------------------------------------------------------------

def solve2(mat: tuple[Real, Real, Real, Real], rhs: tuple[Real, Real]) -> tuple[Real, Real]:
    """Solve mat @ v = rhs for a 2x2 matrix by Cramer's rule."""
    m11, m12, m21, m22 = mat
    det = m11 * m22 - m12 * m21
    return ((m22 * rhs[0] - m12 * rhs[1]) / det, (m11 * rhs[1] - m21 * rhs[0]) / det)


def inverse2(mat: Mat2) -> Mat2:
    """Inverse of a 2x2 matrix."""
    m11, m12, m21, m22 = mat
    det = m11 * m22 - m12 * m21
    return (m22 / det, -m12 / det, -m21 / det, m11 / det)


def matmul2(a: Mat2, b: Mat2) -> Mat2:
    """Product a @ b of two 2x2 matrices."""
    return (a[0] * b[0] + a[1] * b[2], a[0] * b[1] + a[1] * b[3],
            a[2] * b[0] + a[3] * b[2], a[2] * b[1] + a[3] * b[3])


def transpose2(a: tuple[Real, Real, Real, Real]) -> tuple[Real, Real, Real, Real]:
    """Transpose of a 2x2 matrix."""
    return (a[0], a[2], a[1], a[3])


# --- task space --------------------------------------------------------------------------

def task_space_inertia_from_trig(arm: ArmParameters, c1, s1, c12, s12):
    """Task-space inertia Lambda = J^-T M J^-1 of eqs. (24)-(25), kg; arithmetic only.

    Lambda is the inverse of the input gain B2 = J M^-1 J^T of eq. (49); it is singular where
    J is (q2 = 0 or pi).
    """
    jac_inv = inverse2(jacobian_from_trig(arm, c1, s1, c12, s12))
    cos_q2 = elbow_trig(c1, s1, c12, s12)[0]
    return matmul2(transpose2(jac_inv), matmul2(mass_matrix_from_trig(arm, cos_q2), jac_inv))


def task_space_inertia(arm: ArmParameters, q: Vec2) -> Mat2:
    """Lambda(q) of eqs. (24)-(25) (task_space_inertia_from_trig), kg."""
    return task_space_inertia_from_trig(arm, *joint_trig(q))


def nominal_task_inertia(arm: ArmParameters, nominal_configuration: Vec2) -> Vec2:
    """Diagonal nominal inertia Mn of eq. (57), kg, as (Mn_x, Mn_y).

    The diagonal of Lambda at the nominal configuration (the paper uses q = (0, pi/2), where it
    is exactly diag(p2 / L2^2, (p1 - p2) / L1^2)); the off-diagonal terms are dropped so that the
    controller introduces no coupling through model error.
    """
    lam = task_space_inertia(arm, nominal_configuration)
    return (lam[0], lam[3])
