"""Cartesian-space control laws: the paper's chattering-free sliding-mode law and baselines.

All laws read what the DSP read: quantised joint angles and encoder-differenced joint
velocities, plus the desired tip position and velocity. They return the task-space force F
(saturated per axis at ``force_limit``) and the joint torques tau = J(q)^T F (eq. 26).

==========================  =============================================================
``chattering_free_smc``     F(k) = sat[F(k-1) + Mn K (D sigma + sigma')]     (eqs. 17, 56-59)
``sign_smc``                F = Mn (x_d'' + G1 e') + eta sign(sigma)          (Slotine-Sastry)
``boundary_layer_smc``      F = Mn (x_d'' + G1 e') + eta sat(sigma / phi)     (Slotine 1984)
``cartesian_pd``            F = Kp e + Kd e'
``computed_torque``         F = L(q) (x_d'' + Kd e' + Kp e) + L(q) (J M^-1 c - J' q')
==========================  =============================================================

sigma = G1 e + e' (eq. 53) throughout. Mn is the diagonal nominal inertia of eq. (57). The
laws that need the reference acceleration x_d'' take the backward difference of the velocity
reference (zero at the first sample); the computed-torque law uses its own model of the arm
(L = J^-T M J^-1 and c of eqs. 38-39 with the model's parameters; friction not modelled).
"""
from __future__ import annotations

from dataclasses import dataclass, fields

from scara_smc.core.arm import (
    ArmParameters, Vec2, coriolis_centrifugal, forward_kinematics_from_trig,
    jacobian_from_trig, jacobian_rate_times_velocity, joint_torque, joint_trig, mass_matrix,
    solve2, task_space_inertia, tip_velocity)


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
    return tracking_state_from_trig(arm, joint_trig(q), qd, desired_position, desired_velocity)


def tracking_state_from_trig(arm: ArmParameters, trig, qd, desired_position,
                             desired_velocity) -> TrackingState:
    """tracking_state() from (cos q1, sin q1, cos q12, sin q12); arithmetic only."""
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


def _check_positive(law: str, gains) -> None:
    for f in fields(gains):
        value = getattr(gains, f.name)
        values = value if isinstance(value, tuple) else (value,)
        if not all(v > 0.0 for v in values):
            raise ValueError(f"parameter '{law}.{f.name}' = {value}: must be > 0")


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
        _check_positive('chattering_free_smc', self)


def chattering_free_force(previous_force, sigma, previous_sigma, nominal_inertia, update_gain,
                          lyapunov_rate, inverse_period):
    """F(k) of eq. (17) before sat[.], per axis i (arithmetic only: floats or arrays)::

        F_i(k-1) + Mn_i K_i (D_i sigma_i(k) + (sigma_i(k) - sigma_i(k-1)) / T)
    """
    f, mn, k, d, s, s0 = (previous_force, nominal_inertia, update_gain, lyapunov_rate, sigma,
                          previous_sigma)
    return (f[0] + mn[0] * k[0] * (d[0] * s[0] + (s[0] - s0[0]) * inverse_period),
            f[1] + mn[1] * k[1] * (d[1] * s[1] + (s[1] - s0[1]) * inverse_period))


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
        force = clamp_force(chattering_free_force(
            self._previous_force, sigma, previous, self.nominal_inertia, g.update_gain,
            g.lyapunov_rate, inv_t), g.force_limit)
        self._previous_sliding = sigma
        self._previous_force = force
        return ControlOutput(track.error, track.error_rate, sigma, force,
                             joint_torque(track.jacobian, force))


class ReferenceAcceleration:
    """x_d'' by backward difference of the velocity reference, m/s^2 (zero at first);
    arithmetic only, so the velocity may hold floats or arrays."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self._previous: Vec2 | None = None

    def __call__(self, velocity: Vec2, interval: float) -> Vec2:
        previous = velocity if self._previous is None else self._previous
        self._previous = velocity
        return ((velocity[0] - previous[0]) / interval, (velocity[1] - previous[1]) / interval)


@dataclass(frozen=True)
class SignSmcGains:
    """sliding_slope: c11, c22 (1/s); switching_gain: eta per axis (N); force_limit (N)."""

    sliding_slope: Vec2
    switching_gain: Vec2
    force_limit: Vec2

    def __post_init__(self) -> None:
        _check_positive('sign_smc', self)


@dataclass(frozen=True)
class BoundaryLayerSmcGains:
    """As SignSmcGains, plus boundary_layer: the width phi of sat(sigma / phi) (m/s)."""

    sliding_slope: Vec2
    switching_gain: Vec2
    boundary_layer: Vec2
    force_limit: Vec2

    def __post_init__(self) -> None:
        _check_positive('boundary_layer_smc', self)


@dataclass(frozen=True)
class CartesianPdGains:
    """stiffness: Kp per axis (N/m); damping: Kd per axis (N s/m); force_limit (N)."""

    stiffness: Vec2
    damping: Vec2
    force_limit: Vec2

    def __post_init__(self) -> None:
        _check_positive('cartesian_pd', self)


@dataclass(frozen=True)
class ComputedTorqueGains:
    """stiffness: Kp (1/s^2); damping: Kd (1/s) of the error dynamics e'' + Kd e' + Kp e = 0;
    model_inertia_scale: the controller's model of p1, p2, p3 is the nominal arm's times this
    (1 = exact inertia); force_limit (N)."""

    stiffness: Vec2
    damping: Vec2
    model_inertia_scale: float
    force_limit: Vec2

    def __post_init__(self) -> None:
        _check_positive('computed_torque', self)


def _sign(value: float) -> float:
    return 1.0 if value > 0.0 else -1.0 if value < 0.0 else 0.0


def _saturation(value: float) -> float:
    return min(max(value, -1.0), 1.0)


def sliding_mode_force(nominal_inertia, reference_acceleration, sliding_slope, error_rate,
                       switching_gain, switch):
    """F_i = Mn_i (x_d,i'' + c_i e_i') + eta_i switch_i, before saturation (floats or arrays)."""
    mn, acc, c, ed, eta = (nominal_inertia, reference_acceleration, sliding_slope, error_rate,
                           switching_gain)
    return (mn[0] * (acc[0] + c[0] * ed[0]) + eta[0] * switch[0],
            mn[1] * (acc[1] + c[1] * ed[1]) + eta[1] * switch[1])


class SlidingModeControl:
    """Conventional sliding mode on sigma = G1 e + e' with nominal-model feedforward::

        F = Mn (x_d'' + G1 e') + eta switch(sigma)

    switch = sign (``sign_smc``: discontinuous, it chatters) or sat(. / phi)
    (``boundary_layer_smc``: continuous inside |sigma| < phi).
    """

    def __init__(self, arm: ArmParameters, nominal_inertia: Vec2, gains, period: float) -> None:
        self.arm = arm
        self.nominal_inertia = nominal_inertia
        self.gains = gains
        self.period = period
        self._acceleration = ReferenceAcceleration()

    def reset(self) -> None:
        self._acceleration.reset()

    def _switch(self, sigma: Vec2) -> Vec2:
        phi = getattr(self.gains, 'boundary_layer', None)
        if phi is None:
            return (_sign(sigma[0]), _sign(sigma[1]))
        return (_saturation(sigma[0] / phi[0]), _saturation(sigma[1] / phi[1]))

    def update(self, q: Vec2, qd: Vec2, desired_position: Vec2, desired_velocity: Vec2,
               elapsed: float | None = None) -> ControlOutput:
        g = self.gains
        track = tracking_state(self.arm, q, qd, desired_position, desired_velocity)
        sigma = sliding_surface(g.sliding_slope, track.error, track.error_rate)
        acc = self._acceleration(desired_velocity, self.period if elapsed is None else elapsed)
        force = clamp_force(sliding_mode_force(
            self.nominal_inertia, acc, g.sliding_slope, track.error_rate, g.switching_gain,
            self._switch(sigma)), g.force_limit)
        return ControlOutput(track.error, track.error_rate, sigma, force,
                             joint_torque(track.jacobian, force))


class CartesianPd:
    """F = Kp e + Kd e' (a spring and damper pulling the tip to the setpoint)."""

    def __init__(self, arm: ArmParameters, gains: CartesianPdGains) -> None:
        self.arm = arm
        self.gains = gains

    def reset(self) -> None:
        pass

    def update(self, q: Vec2, qd: Vec2, desired_position: Vec2, desired_velocity: Vec2,
               elapsed: float | None = None) -> ControlOutput:
        g = self.gains
        track = tracking_state(self.arm, q, qd, desired_position, desired_velocity)
        e, ed = track.error, track.error_rate
        force = clamp_force((g.stiffness[0] * e[0] + g.damping[0] * ed[0],
                             g.stiffness[1] * e[1] + g.damping[1] * ed[1]), g.force_limit)
        return ControlOutput(e, ed, (0.0, 0.0), force, joint_torque(track.jacobian, force))


class ComputedTorque:
    """Operational-space computed torque with the controller's own model of the arm::

        a* = x_d'' + Kd e' + Kp e
        F  = L(q) (a* + J M^-1 c(q, q') - J'(q, q') q')

    which linearises the tip dynamics exactly when the model is exact and friction is absent.
    """

    def __init__(self, arm: ArmParameters, gains: ComputedTorqueGains, period: float) -> None:
        self.arm = arm
        self.period = period
        self.gains = gains
        self._acceleration = ReferenceAcceleration()

    @property
    def gains(self) -> ComputedTorqueGains:
        return self._gains

    @gains.setter
    def gains(self, gains: ComputedTorqueGains) -> None:
        self._gains = gains
        s = gains.model_inertia_scale
        a = self.arm
        self.model = ArmParameters(a.p1 * s, a.p2 * s, a.p3 * s, a.link1_length, a.link2_length)

    def reset(self) -> None:
        self._acceleration.reset()

    def update(self, q: Vec2, qd: Vec2, desired_position: Vec2, desired_velocity: Vec2,
               elapsed: float | None = None) -> ControlOutput:
        g = self.gains
        track = tracking_state(self.arm, q, qd, desired_position, desired_velocity)
        e, ed = track.error, track.error_rate
        acc = self._acceleration(desired_velocity, self.period if elapsed is None else elapsed)
        jac = track.jacobian
        qdd_bias = solve2(mass_matrix(self.model, q), coriolis_centrifugal(self.model, q, qd))
        bias = tip_velocity(jac, qdd_bias)
        jdqd = jacobian_rate_times_velocity(self.arm, q, qd)
        target = (acc[0] + g.damping[0] * ed[0] + g.stiffness[0] * e[0] + bias[0] - jdqd[0],
                  acc[1] + g.damping[1] * ed[1] + g.stiffness[1] * e[1] + bias[1] - jdqd[1])
        lam = task_space_inertia(self.model, q)
        force = clamp_force((lam[0] * target[0] + lam[1] * target[1],
                             lam[2] * target[0] + lam[3] * target[1]), g.force_limit)
        return ControlOutput(e, ed, (0.0, 0.0), force, joint_torque(jac, force))
