"""A law written outside scara_smc, as a user would: F = Kp e + Kd e' + Mn x_d''.

It is one module whose Gains carry their definitions and defaults; a test registers it as
an entry point of the group ``scara_smc.laws`` and runs it through simulate, the sweep and
the node graph.
"""
from __future__ import annotations

from dataclasses import dataclass

from scara_smc.core.arithmetic import SCALAR
from scara_smc.core.arm import Vec2
from scara_smc.core.laws.gains import per_axis_gain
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
    """Kp, Kd and the saturation of F, each with the default a user's law would ship."""

    stiffness: Vec2 = per_axis_gain('Kp per axis.', 'N/m', upper=1e7, default=(2.0e5, 1.5e5))
    damping: Vec2 = per_axis_gain('Kd per axis.', 'N s/m', upper=1e6, default=(900.0, 500.0))
    force_limit: Vec2 = per_axis_gain('Saturation of F per axis.', 'N', default=(150.0, 150.0))


class ThrowawayPd(Law):
    """PD on the tip error with the nominal inertia times the reference acceleration."""

    Gains = Gains
    tracking_bound = (6e-3, 18e-3)  # RMS, max |e| on the paper's line, m

    def initial_state(self) -> PreviousReference:
        return PreviousReference(None)

    def step(self, state: PreviousReference, inputs: LawInputs, ops=SCALAR
             ) -> tuple[ControlOutput, PreviousReference]:
        g, mn = self.gains, self.model.nominal_inertia
        track = tracking_state(self.model.arm, inputs)
        acceleration = reference_acceleration(inputs.desired_velocity, state.desired_velocity,
                                              inputs.interval)
        e, ed = track.error, track.error_rate
        force = clamp_force(ops, tuple(
            g.stiffness[i] * e[i] + g.damping[i] * ed[i] + mn[i] * acceleration[i]
            for i in (0, 1)), g.force_limit)
        return output(track, (0.0, 0.0), force), PreviousReference(inputs.desired_velocity)
