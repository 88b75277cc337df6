"""What the control laws share: their inputs and outputs and the terms of eqs. (52)-(54).

Every function here is arithmetic on its arguments, so it serves one arm (floats) and many
arms stepped together (numpy arrays, one element per arm) alike.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from scara_smc.core.arm import (
    ArmParameters,
    Vec2,
    forward_kinematics_from_trig,
    jacobian_from_trig,
    joint_torque,
    tip_velocity,
)


@dataclass(frozen=True)
class LawModel:
    """What a law knows of the arm and the loop, fixed for a run.

    arm: the controller's (nominal) arm parameters. nominal_inertia: Mn of eq. (57), kg.
    period: the nominal sample period T, s.
    """

    arm: ArmParameters
    nominal_inertia: Vec2
    period: float


@dataclass(frozen=True)
class LawInputs:
    """One sample of what the DSP read.

    trig: (cos q1, sin q1, cos(q1 + q2), sin(q1 + q2)) of the measured joint angles.
    joint_velocity: the encoder-differenced q', rad/s.
    desired_position: x_d, m. desired_velocity: x_d', m/s.
    interval: time since the previous sample, s (the period, except in real-time runs).
    """

    trig: tuple[Any, Any, Any, Any]
    joint_velocity: Vec2
    desired_position: Vec2
    desired_velocity: Vec2
    interval: float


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


class Law:
    """What every law keeps: the model it knows and its gains (the ControlLaw constructor)."""

    def __init__(self, model: LawModel, gains) -> None:
        self.model = model
        self.gains = gains


@dataclass(frozen=True)
class PreviousReference:
    """x_d'(k-1), m/s, for the backward-differenced x_d'' (None before the first sample):
    the state of the laws that use the reference acceleration."""

    desired_velocity: Vec2 | None


@dataclass(frozen=True)
class TrackingState:
    """Tip error, its rate and the Jacobian at the measured joint angles."""

    error: Vec2
    error_rate: Vec2
    jacobian: tuple[Any, Any, Any, Any]


def tracking_state(arm: ArmParameters, inputs: LawInputs) -> TrackingState:
    """e = x_d - f(q) and e' = x_d' - J(q) q' (eqs. 20, 52), with J(q)."""
    x = forward_kinematics_from_trig(arm, *inputs.trig)
    jac = jacobian_from_trig(arm, *inputs.trig)
    xd = tip_velocity(jac, inputs.joint_velocity)
    p, v = inputs.desired_position, inputs.desired_velocity
    return TrackingState((p[0] - x[0], p[1] - x[1]), (v[0] - xd[0], v[1] - xd[1]), jac)


def sliding_surface(sliding_slope: Vec2, error: Vec2, error_rate: Vec2) -> Vec2:
    """sigma = G1 e + e' with G1 = diag(c11, c22) (eqs. 53-54), m/s."""
    return (sliding_slope[0] * error[0] + error_rate[0],
            sliding_slope[1] * error[1] + error_rate[1])


def clamp_force(ops, force: Vec2, limit: Vec2) -> Vec2:
    """sat[.] of eq. (17): each axis of F clamped to [-limit, limit], N."""
    return (ops.clip(force[0], -limit[0], limit[0]), ops.clip(force[1], -limit[1], limit[1]))


def reference_acceleration(velocity: Vec2, previous_velocity: Vec2 | None,
                           interval: float) -> Vec2:
    """x_d'' by backward difference of the velocity reference, m/s^2 (zero at the first
    sample, where there is no previous velocity)."""
    if previous_velocity is None:
        return (0.0, 0.0)
    return ((velocity[0] - previous_velocity[0]) / interval,
            (velocity[1] - previous_velocity[1]) / interval)


def output(track: TrackingState, sliding: Vec2, force: Vec2) -> ControlOutput:
    """The sample's output with tau = J^T F (eq. 26)."""
    return ControlOutput(track.error, track.error_rate, sliding, force,
                         joint_torque(track.jacobian, force))
