"""Slotine's boundary layer: F = Mn (x_d'' + G1 e') + eta sat(sigma / phi), continuous
inside |sigma| < phi."""
from __future__ import annotations

from dataclasses import dataclass

from scara_smc.core.arm import Vec2
from scara_smc.core.laws.sliding_mode import SlidingModeLaw


@dataclass(frozen=True)
class Gains:
    """As sign_smc's, plus boundary_layer: the width phi of sat(sigma / phi) (m/s)."""

    sliding_slope: Vec2
    switching_gain: Vec2
    boundary_layer: Vec2
    force_limit: Vec2


class BoundaryLayerSmc(SlidingModeLaw):
    """switch(sigma) = sat(sigma / phi), per axis."""

    Gains = Gains

    def switch(self, ops, sigma: Vec2) -> Vec2:
        phi = self.gains.boundary_layer
        return (ops.clip(sigma[0] / phi[0], -1.0, 1.0), ops.clip(sigma[1] / phi[1], -1.0, 1.0))


LAW = BoundaryLayerSmc
