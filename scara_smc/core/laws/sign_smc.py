"""Slotine-Sastry sliding mode: F = Mn (x_d'' + G1 e') + eta sign(sigma) (it chatters)."""
from __future__ import annotations

from dataclasses import dataclass

from scara_smc.core.arm import Vec2
from scara_smc.core.laws.sliding_mode import SlidingModeLaw


@dataclass(frozen=True)
class Gains:
    """sliding_slope: c11, c22 (1/s); switching_gain: eta per axis (N); force_limit (N)."""

    sliding_slope: Vec2
    switching_gain: Vec2
    force_limit: Vec2


class SignSmc(SlidingModeLaw):
    """switch(sigma) = sign(sigma), per axis."""

    Gains = Gains

    def switch(self, ops, sigma: Vec2) -> Vec2:
        return (ops.sign(sigma[0]), ops.sign(sigma[1]))


LAW = SignSmc
