"""Slotine-Sastry sliding mode: F = Mn (x_d'' + G1 e') + eta sign(sigma) (it chatters)."""
from __future__ import annotations

from dataclasses import dataclass

from scara_smc.core.arm import Vec2
from scara_smc.core.laws.gains import force_limit_gain, per_axis_gain, sliding_slope_gain
from scara_smc.core.laws.sliding_mode import SlidingModeLaw


@dataclass(frozen=True)
class Gains:
    """The sliding surface, the switching amplitude eta and the saturation of F."""

    sliding_slope: Vec2 = sliding_slope_gain()
    switching_gain: Vec2 = per_axis_gain(
        'eta per axis, the amplitude of the switching term eta sign(sigma).', 'N')
    force_limit: Vec2 = force_limit_gain()


class SignSmc(SlidingModeLaw):
    """switch(sigma) = sign(sigma), per axis."""

    Gains = Gains
    tracking_bound = (0.5e-3, 1.5e-3)  # RMS, max |e| on the paper's line, m

    def switch(self, ops, sigma: Vec2) -> Vec2:
        return (ops.sign(sigma[0]), ops.sign(sigma[1]))


LAW = SignSmc
