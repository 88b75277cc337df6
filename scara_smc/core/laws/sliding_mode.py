"""Conventional sliding mode on sigma = G1 e + e' with nominal-model feedforward::

    F = Mn (x_d'' + G1 e') + eta switch(sigma)

The shared part of sign_smc (switch = sign: discontinuous, it chatters) and
boundary_layer_smc (switch = sat(sigma / phi): continuous inside |sigma| < phi).
"""
from __future__ import annotations

from dataclasses import dataclass

from scara_smc.core.arm import Vec2
from scara_smc.core.laws.terms import (
    ControlOutput,
    LawInputs,
    LawModel,
    clamp_force,
    output,
    reference_acceleration,
    sliding_surface,
    tracking_state,
)


@dataclass(frozen=True)
class State:
    """x_d'(k-1), m/s, for the backward-differenced x_d'' (None before the first sample)."""

    desired_velocity: Vec2 | None


def sliding_mode_force(nominal_inertia, reference_acceleration, sliding_slope, error_rate,
                       switching_gain, switch):
    """F_i = Mn_i (x_d,i'' + c_i e_i') + eta_i switch_i, before saturation."""
    mn, acc, c, ed, eta = (nominal_inertia, reference_acceleration, sliding_slope, error_rate,
                           switching_gain)
    return (mn[0] * (acc[0] + c[0] * ed[0]) + eta[0] * switch[0],
            mn[1] * (acc[1] + c[1] * ed[1]) + eta[1] * switch[1])


class SlidingModeLaw:
    """F = Mn (x_d'' + G1 e') + eta switch(sigma); a subclass gives ``switch``."""

    def __init__(self, model: LawModel, gains) -> None:
        self.model = model
        self.gains = gains

    def initial_state(self) -> State:
        return State(None)

    def switch(self, ops, sigma: Vec2) -> Vec2:
        raise NotImplementedError

    def step(self, state: State, inputs: LawInputs, ops) -> tuple[ControlOutput, State]:
        g = self.gains
        track = tracking_state(self.model.arm, inputs)
        sigma = sliding_surface(g.sliding_slope, track.error, track.error_rate)
        acc = reference_acceleration(inputs.desired_velocity, state.desired_velocity,
                                     inputs.interval)
        force = clamp_force(ops, sliding_mode_force(
            self.model.nominal_inertia, acc, g.sliding_slope, track.error_rate,
            g.switching_gain, self.switch(ops, sigma)), g.force_limit)
        return output(track, sigma, force), State(inputs.desired_velocity)
