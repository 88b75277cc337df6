"""Conventional sliding mode on sigma = G1 e + e' with nominal-model feedforward::

    F = Mn (x_d'' + G1 e') + eta switch(sigma)

The shared part of sign_smc (switch = sign: discontinuous, it chatters) and
boundary_layer_smc (switch = sat(sigma / phi): continuous inside |sigma| < phi).
"""
from __future__ import annotations

from scara_smc.core.arithmetic import SCALAR
from scara_smc.core.arm import Vec2
from scara_smc.core.laws.terms import (
    ControlOutput,
    Law,
    LawInputs,
    PreviousReference,
    clamp_force,
    output,
    reference_acceleration,
    sliding_surface,
    tracking_state,
)


def sliding_mode_force(nominal_inertia, reference_acceleration, sliding_slope, error_rate,
                       switching_gain, switch):
    """F_i = Mn_i (x_d,i'' + c_i e_i') + eta_i switch_i, before saturation."""
    mn, acc, c, ed, eta = (nominal_inertia, reference_acceleration, sliding_slope, error_rate,
                           switching_gain)
    return (mn[0] * (acc[0] + c[0] * ed[0]) + eta[0] * switch[0],
            mn[1] * (acc[1] + c[1] * ed[1]) + eta[1] * switch[1])


class SlidingModeLaw(Law):
    """F = Mn (x_d'' + G1 e') + eta switch(sigma); a subclass gives ``switch``."""

    def initial_state(self) -> PreviousReference:
        return PreviousReference(None)

    def switch(self, ops, sigma: Vec2) -> Vec2:
        raise NotImplementedError

    def step(self, state: PreviousReference, inputs: LawInputs,
             ops=SCALAR) -> tuple[ControlOutput, PreviousReference]:
        g = self.gains
        track = tracking_state(self.model.arm, inputs)
        sigma = sliding_surface(g.sliding_slope, track.error, track.error_rate)
        acc = reference_acceleration(inputs.desired_velocity, state.desired_velocity,
                                     inputs.interval)
        force = clamp_force(ops, sliding_mode_force(
            self.model.nominal_inertia, acc, g.sliding_slope, track.error_rate,
            g.switching_gain, self.switch(ops, sigma)), g.force_limit)
        return output(track, sigma, force), PreviousReference(inputs.desired_velocity)
