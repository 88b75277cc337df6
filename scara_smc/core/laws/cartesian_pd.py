"""Cartesian PD: F = Kp e + Kd e' (a spring and damper pulling the tip to the setpoint)."""
from __future__ import annotations

from dataclasses import dataclass

from scara_smc.core.arithmetic import SCALAR
from scara_smc.core.arm import Vec2
from scara_smc.core.laws.gains import force_limit_gain, per_axis_gain
from scara_smc.core.laws.terms import (
    ControlOutput,
    Law,
    LawInputs,
    clamp_force,
    output,
    tracking_state,
)


@dataclass(frozen=True)
class Gains:
    """Kp, Kd and the saturation of F."""

    stiffness: Vec2 = per_axis_gain("Kp per axis of F = Kp e + Kd e'.", 'N/m', upper=1e7)
    damping: Vec2 = per_axis_gain("Kd per axis of F = Kp e + Kd e'.", 'N s/m', upper=1e6)
    force_limit: Vec2 = force_limit_gain()


class CartesianPd(Law):
    """The law of the module docstring; it has no state."""

    Gains = Gains
    tracking_bound = (6e-3, 18e-3)  # RMS, max |e| on the paper's line, m

    def initial_state(self) -> None:
        return None

    def step(self, state: None, inputs: LawInputs, ops=SCALAR) -> tuple[ControlOutput, None]:
        g = self.gains
        track = tracking_state(self.model.arm, inputs)
        e, ed = track.error, track.error_rate
        force = clamp_force(ops, (g.stiffness[0] * e[0] + g.damping[0] * ed[0],
                                  g.stiffness[1] * e[1] + g.damping[1] * ed[1]), g.force_limit)
        return output(track, (0.0, 0.0), force), None


LAW = CartesianPd
