"""Slotine's boundary layer: F = Mn (x_d'' + G1 e') + eta sat(sigma / phi), continuous
inside |sigma| < phi."""
from __future__ import annotations

from dataclasses import dataclass

from scara_smc.core.arm import Vec2
from scara_smc.core.laws.gains import force_limit_gain, per_axis_gain, sliding_slope_gain
from scara_smc.core.laws.sliding_mode import SlidingModeLaw


@dataclass(frozen=True)
class Gains:
    """As sign_smc's, plus boundary_layer: the width phi of sat(sigma / phi)."""

    sliding_slope: Vec2 = sliding_slope_gain()
    switching_gain: Vec2 = per_axis_gain(
        'eta per axis, the amplitude of eta sat(sigma / phi).', 'N')
    boundary_layer: Vec2 = per_axis_gain('phi per axis, the width of the boundary layer.', 'm/s')
    force_limit: Vec2 = force_limit_gain()


class BoundaryLayerSmc(SlidingModeLaw):
    """switch(sigma) = sat(sigma / phi), per axis."""

    Gains = Gains
    tracking_bound = (1e-3, 3e-3)  # RMS, max |e| on the paper's line, m

    def switch(self, ops, sigma: Vec2) -> Vec2:
        phi = self.gains.boundary_layer
        return (ops.clip(sigma[0] / phi[0], -1.0, 1.0), ops.clip(sigma[1] / phi[1], -1.0, 1.0))


LAW = BoundaryLayerSmc
