"""Operational-space computed torque with the controller's own model of the arm::

    a* = x_d'' + Kd e' + Kp e
    F  = L(q) (a* + J M^-1 c(q, q') - J'(q, q') q')

with L = J^-T M J^-1 and c of eqs. (38)-(39) for the model's parameters (friction not
modelled); it linearises the tip dynamics exactly when the model is exact and friction is
absent. The model is the nominal arm with p1, p2, p3 times model_inertia_scale s: M and c
are linear in the p's, so J M^-1 c does not depend on s and L is s times the nominal arm's.
"""
from __future__ import annotations

from dataclasses import dataclass

from scara_smc.core.arithmetic import SCALAR
from scara_smc.core.arm import (
    Vec2,
    coriolis_centrifugal_from_trig,
    elbow_trig,
    jacobian_rate_times_velocity_from_trig,
    mass_matrix_from_trig,
    solve2,
    task_space_inertia_from_trig,
    tip_velocity,
)
from scara_smc.core.laws.gains import force_limit_gain, per_axis_gain, scalar_gain
from scara_smc.core.laws.terms import (
    ControlOutput,
    Law,
    LawInputs,
    PreviousReference,
    clamp_force,
    output,
    reference_acceleration,
    tracking_state,
)


@dataclass(frozen=True)
class Gains:
    """Kp, Kd of the error dynamics, the model's inertia scale and the saturation of F."""

    stiffness: Vec2 = per_axis_gain(
        "Kp per axis of the error dynamics e'' + Kd e' + Kp e = 0.", '1/s^2', upper=1e7)
    damping: Vec2 = per_axis_gain(
        "Kd per axis of the error dynamics e'' + Kd e' + Kp e = 0.", '1/s')
    model_inertia_scale: float = scalar_gain(
        "The controller's model of p1, p2, p3 is the nominal arm's times this (1 = exact).",
        upper=100.0)
    force_limit: Vec2 = force_limit_gain()


class ComputedTorque(Law):
    """The law of the module docstring."""

    Gains = Gains
    tracking_bound = (6e-3, 8e-3)  # RMS, max |e| on the paper's line, m

    def initial_state(self) -> PreviousReference:
        return PreviousReference(None)

    def step(self, state: PreviousReference, inputs: LawInputs,
             ops=SCALAR) -> tuple[ControlOutput, PreviousReference]:
        g, arm, trig = self.gains, self.model.arm, inputs.trig
        qd1, qd2 = inputs.joint_velocity
        track = tracking_state(arm, inputs)
        e, ed = track.error, track.error_rate
        acc = reference_acceleration(inputs.desired_velocity, state.desired_velocity,
                                     inputs.interval)
        cos_q2, sin_q2 = elbow_trig(*trig)
        qdd_bias = solve2(mass_matrix_from_trig(arm, cos_q2),
                          coriolis_centrifugal_from_trig(arm, sin_q2, qd1, qd2))
        bias = tip_velocity(track.jacobian, qdd_bias)
        jdqd = jacobian_rate_times_velocity_from_trig(arm, *trig, qd1, qd2)
        target = (acc[0] + g.damping[0] * ed[0] + g.stiffness[0] * e[0] + bias[0] - jdqd[0],
                  acc[1] + g.damping[1] * ed[1] + g.stiffness[1] * e[1] + bias[1] - jdqd[1])
        s = g.model_inertia_scale
        lam = task_space_inertia_from_trig(arm, *trig)
        force = clamp_force(ops, (s * (lam[0] * target[0] + lam[1] * target[1]),
                                  s * (lam[2] * target[0] + lam[3] * target[1])), g.force_limit)
        return output(track, (0.0, 0.0), force), PreviousReference(inputs.desired_velocity)


LAW = ComputedTorque
