"""The paper's chattering-free sliding-mode law, eqs. (17) and (56)-(59)::

    sigma(k)  = G1 e(k) + e'(k)
    sigma'(k) = (sigma(k) - sigma(k-1)) / T
    F(k)      = sat[ F(k-1) + Mn K (D sigma(k) + sigma'(k)) ]
    tau(k)    = J(q(k))^T F(k)

F(k-1) is the stored *saturated* force, which is the anti-windup. The only model it uses is
the diagonal nominal task inertia Mn (arm.nominal_task_inertia). At the first sample
sigma(k-1) is taken equal to sigma(k) (no derivative kick) and F(k-1) = 0.
"""
from __future__ import annotations

from dataclasses import dataclass

from scara_smc.core.arithmetic import SCALAR
from scara_smc.core.arm import Vec2
from scara_smc.core.laws.gains import force_limit_gain, per_axis_gain, sliding_slope_gain
from scara_smc.core.laws.terms import (
    ControlOutput,
    Law,
    LawInputs,
    clamp_force,
    output,
    sliding_surface,
    tracking_state,
)


@dataclass(frozen=True)
class Gains:
    """Gains of the chattering-free law (paper eq. 60 gives c, d, k)."""

    sliding_slope: Vec2 = sliding_slope_gain(upper=1e4)
    lyapunov_rate: Vec2 = per_axis_gain(
        "d11, d22, the diagonal of D in V' = -sigma^T D sigma (eq. 7).", '1/s', upper=1e4)
    update_gain: Vec2 = per_axis_gain(
        'k11, k22, the diagonal tuning gain K (dimensionless).', upper=10.0)
    force_limit: Vec2 = force_limit_gain()


@dataclass(frozen=True)
class State:
    """F(k-1), N (saturated), and sigma(k-1), m/s (None before the first sample)."""

    force: Vec2
    sliding: Vec2 | None


def force_update(previous_force, sigma, previous_sigma, nominal_inertia, update_gain,
                 lyapunov_rate, interval):
    """F(k) of eq. (17) before sat[.], per axis i::

        F_i(k-1) + Mn_i K_i (D_i sigma_i(k) + (sigma_i(k) - sigma_i(k-1)) / T)
    """
    f, mn, k, d, s, s0 = (previous_force, nominal_inertia, update_gain, lyapunov_rate, sigma,
                          previous_sigma)
    return (f[0] + mn[0] * k[0] * (d[0] * s[0] + (s[0] - s0[0]) / interval),
            f[1] + mn[1] * k[1] * (d[1] * s[1] + (s[1] - s0[1]) / interval))


class ChatteringFreeSmc(Law):
    """The law of the module docstring."""

    Gains = Gains
    tracking_bound = (2.5e-3, 8e-3)  # RMS, max |e| on the paper's line, m

    def initial_state(self) -> State:
        return State((0.0, 0.0), None)

    def step(self, state: State, inputs: LawInputs, ops=SCALAR) -> tuple[ControlOutput, State]:
        g = self.gains
        track = tracking_state(self.model.arm, inputs)
        sigma = sliding_surface(g.sliding_slope, track.error, track.error_rate)
        previous = sigma if state.sliding is None else state.sliding
        force = clamp_force(ops, force_update(
            state.force, sigma, previous, self.model.nominal_inertia, g.update_gain,
            g.lyapunov_rate, inputs.interval), g.force_limit)
        return output(track, sigma, force), State(force, sigma)


LAW = ChatteringFreeSmc
