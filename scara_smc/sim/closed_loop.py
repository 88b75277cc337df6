"""The plant's half of the closed loop, one place for the plant node, simulate and the sweep.

At sample k (t_k = k T), as the DSP servo system ran it:

1. ``read()``: the encoders are sampled at the true joint angles q(t_k): quantised angles
   and backward-difference velocities of the counts (core.encoder), handed on
   ``measurement_delay_samples`` samples later (normally at once);
2. the law computes tau(k) from that reading (the caller: a law object, a node, arrays);
3. ``advance(tau)``: the amplifiers hold saturate(tau(k)) and the tip force F_ext(t_k) over
   [t_k, t_k+1), and the arm is integrated to q(t_k+1) (core.dynamics.step, RK4 sub-steps).

One arm (floats, SCALAR) or many stepped together (``runs`` arrays of one element per arm,
ARRAY or compiled; the sweep). The ROS-free timing is the node graph's in lock-step.
"""
from __future__ import annotations

import functools
from typing import Any, Callable

import numpy as np

from scara_smc.core import dynamics
from scara_smc.core.arithmetic import ARRAY, SCALAR
from scara_smc.core.arm import Vec2
from scara_smc.core.dynamics import ArmState
from scara_smc.core.encoder import JointEncoders
from scara_smc.params.build import ExperimentSetup
from scara_smc.sim import compiled as compiled_plant


class PlantSide:
    """The arm, its amplifiers and its encoders from an ExperimentSetup, at sample
    ``sample`` (the index of the sample time ``state`` belongs to)."""

    def __init__(self, setup: ExperimentSetup, runs: int | None = None,
                 compiled: bool | None = None) -> None:
        """``runs``: None for one arm on floats, else that many arms in arrays, stepped by
        compiled code (scara_smc.sim.compiled) when ``compiled`` (None: when numba is
        installed), else by numpy (ARRAY)."""
        self.setup = setup
        self.ops = SCALAR if runs is None else ARRAY
        self._step: Callable[..., tuple[ArmState, Any]] = functools.partial(dynamics.step,
                                                                            ops=self.ops)
        if runs is not None and compiled_plant.resolve(compiled):
            self._step = compiled_plant.CompiledDynamics(runs).step
        start = setup.initial_state
        if runs is not None:  # many arms, all at rest at the initial pose
            start = ArmState((np.full(runs, start.q[0]), np.full(runs, start.q[1])),
                             (np.zeros(runs), np.zeros(runs)))
        self.state: ArmState = start
        self.sample = 0
        self.applied: Vec2 = (0.0, 0.0)  # the torque held over the last period, N m
        self._encoders = JointEncoders(setup.encoder, setup.period, start.q, self.ops)
        self._delay = setup.delay_line()

    def read(self, elapsed: float | None = None) -> tuple[Vec2, Vec2]:
        """The encoders' reading at the current state: (angles rad, velocities rad/s), after
        the measurement delay. ``elapsed``: s since the previous reading (real time), else
        the period."""
        return self._delay.push(self._encoders.read(self.state.q, elapsed))

    def advance(self, torque) -> Vec2:
        """Integrate one period from the current sample under ``torque`` (N m) held; the
        torque applied after saturation."""
        plant = self.setup.disturbance.acting_on(self.setup.plant,
                                                 self.sample * self.setup.period)
        self.state, self.applied = self._step(plant, self.state, torque, self.setup.period)
        self.sample += 1
        return self.applied
