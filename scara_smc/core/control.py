"""Cartesian-space control laws; the paper's chattering-free sliding-mode law.

All laws read what the DSP read: quantised joint angles and encoder-differenced joint
velocities, plus the desired tip position and velocity. They return the task-space force F
and the joint torques tau = J(q)^T F (eq. 26).
"""
from __future__ import annotations

from dataclasses import dataclass

from scara_smc.core.arm import (
    ArmParameters, Vec2, forward_kinematics_from_trig, jacobian_from_trig, joint_torque,
    joint_trig, tip_velocity)


@dataclass(frozen=True)
class ControlOutput:
    """One sample of a control law.

    error: e = x_d - x from the measured joints, m (eq. 52).
    error_rate: e' = x_d' - J q', m/s.
    sliding: sigma = G1 e + e', m/s (eq. 53); zero for laws without a sliding surface.
    force: task-space force F, N.
    torque: joint torques tau = J^T F, N m (eq. 26), before the amplifiers saturate them.
    """

    error: Vec2
    error_rate: Vec2
    sliding: Vec2
    force: Vec2
    torque: Vec2


@dataclass(frozen=True)
class TrackingState:
    """Tip error, its rate and the Jacobian at the measured joint angles."""

    error: Vec2
    error_rate: Vec2
    jacobian: tuple[float, float, float, float]


def tracking_state(arm: ArmParameters, q: Vec2, qd: Vec2, desired_position: Vec2,
                   desired_velocity: Vec2) -> TrackingState:
    """e = x_d - f(q) and e' = x_d' - J(q) q' (eqs. 20, 52), with J(q)."""
    trig = joint_trig(q)
    x = forward_kinematics_from_trig(arm, *trig)
    jac = jacobian_from_trig(arm, *trig)
    xd = tip_velocity(jac, qd)
    return TrackingState((desired_position[0] - x[0], desired_position[1] - x[1]),
                         (desired_velocity[0] - xd[0], desired_velocity[1] - xd[1]), jac)


def sliding_surface(sliding_slope: Vec2, error: Vec2, error_rate: Vec2) -> Vec2:
    """sigma = G1 e + e' with G1 = diag(c11, c22) (eqs. 53-54), m/s."""
    return (sliding_slope[0] * error[0] + error_rate[0],
            sliding_slope[1] * error[1] + error_rate[1])


def clamp_force(force: Vec2, limit: Vec2) -> Vec2:
    """sat[.] of eq. (17): clamp each axis of F to [-limit, limit], N."""
    return (min(max(force[0], -limit[0]), limit[0]), min(max(force[1], -limit[1]), limit[1]))


@dataclass(frozen=True)
class ChatteringFreeGains:
    """Gains of the chattering-free law (paper eq. 60 gives c, d, k).

    sliding_slope: (c11, c22) slopes of the sliding lines, 1/s.
    lyapunov_rate: (d11, d22) diagonal of D in V' = -sigma^T D sigma, 1/s.
    update_gain: (k11, k22) diagonal of the tuning gain K, dimensionless.
    force_limit: bound of the saturation sat[.] on each axis of F, N.
    """

    sliding_slope: Vec2
    lyapunov_rate: Vec2
    update_gain: Vec2
    force_limit: Vec2

    def __post_init__(self) -> None:
        for name in ('sliding_slope', 'lyapunov_rate', 'update_gain', 'force_limit'):
            value = getattr(self, name)
            if not (len(value) == 2 and min(value) > 0.0):
                raise ValueError(f"parameter 'chattering_free_smc.{name}' = {list(value)}: "
                                 'must be two values > 0')


class ChatteringFreeSlidingMode:
    """The chattering-free sliding-mode law of eqs. (17), (56)-(59)::

        sigma(k)  = G1 e(k) + e'(k)
        sigma'(k) = (sigma(k) - sigma(k-1)) / T
        F(k)      = sat[ F(k-1) + Mn K (D sigma(k) + sigma'(k)) ]
        tau(k)    = J(q(k))^T F(k)

    F(k-1) is the stored *saturated* force, which is the anti-windup. The only model it uses
    is the diagonal nominal task inertia Mn (arm.nominal_task_inertia). At the first sample
    sigma(k-1) is taken equal to sigma(k) (no derivative kick) and F(k-1) = 0.
    """

    def __init__(self, arm: ArmParameters, nominal_inertia: Vec2, gains: ChatteringFreeGains,
                 period: float) -> None:
        self.arm = arm
        self.nominal_inertia = nominal_inertia
        self.gains = gains
        self.period = period
        self.reset()

    def reset(self) -> None:
        """Forget the stored force and sliding function (start of an experiment)."""
        self._previous_sliding: Vec2 | None = None
        self._previous_force: Vec2 = (0.0, 0.0)

    def update(self, q: Vec2, qd: Vec2, desired_position: Vec2, desired_velocity: Vec2,
               elapsed: float | None = None) -> ControlOutput:
        """Run one sample from measured joints q (rad), qd (rad/s) and the setpoint.

        ``elapsed`` is the time since the previous sample (s), the T of eq. (59); it defaults
        to the nominal period and differs from it only in real-time runs.
        """
        g = self.gains
        track = tracking_state(self.arm, q, qd, desired_position, desired_velocity)
        sigma = sliding_surface(g.sliding_slope, track.error, track.error_rate)
        previous = sigma if self._previous_sliding is None else self._previous_sliding
        inv_t = 1.0 / (self.period if elapsed is None else elapsed)
        mn, k, d, f = self.nominal_inertia, g.update_gain, g.lyapunov_rate, self._previous_force
        force = clamp_force(
            (f[0] + mn[0] * k[0] * (d[0] * sigma[0] + (sigma[0] - previous[0]) * inv_t),
             f[1] + mn[1] * k[1] * (d[1] * sigma[1] + (sigma[1] - previous[1]) * inv_t)),
            g.force_limit)
        self._previous_sliding = sigma
        self._previous_force = force
        return ControlOutput(track.error, track.error_rate, sigma, force,
                             joint_torque(track.jacobian, force))
