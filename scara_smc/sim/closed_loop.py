"""The closed loop, built once: the plant side, the setpoints and the law, stepped sample by
sample, each sample handed to observers (what a run records or measures).

At sample k (t_k = k T), as the DSP servo system ran it:

1. ``PlantSide.read()``: the encoders are sampled at the true joint angles q(t_k):
   quantised angles and backward-difference velocities of the counts (core.encoder), handed
   on ``measurement_delay_samples`` samples later (normally at once);
2. the law computes F(k) and tau(k) = J^T F(k) (eq. 26) from that reading and the setpoint
   x_d(t_k), x_d'(t_k) (core.laws.checked_step: its output is checked);
3. ``PlantSide.apply(tau)``: the amplifiers hold saturate(tau(k)) and the tip force
   F_ext(t_k) over [t_k, t_k+1), and the arm is integrated to q(t_k+1) (core.dynamics.step,
   RK4 sub-steps); after the last sample nothing is integrated.

There is no transport delay: the command computed from sample k acts from t_k on, as the
DSP did (its computation took a small fraction of the 1 ms period). One arm (floats, SCALAR)
or many stepped together (``runs`` arrays of one element per arm, ARRAY or compiled; the
sweep). The ROS-free timing is the node graph's in lock-step: the plant node runs the same
PlantSide (rt.plant_loop), and ``simulate`` equals the graph's run.

``simulate``, the sweep, the claims' references (through simulate) and the tests all step the
loop here; a new kind of run is an observer: a callable taking each LoopSample.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Callable, Protocol

import numpy as np

from scara_smc.core import dynamics
from scara_smc.core.arithmetic import ARRAY, SCALAR
from scara_smc.core.arm import Vec2, joint_trig
from scara_smc.core.dynamics import ArmState
from scara_smc.core.encoder import JointEncoders
from scara_smc.core.laws import ControlLaw, ControlOutput, LawInputs, checked_step
from scara_smc.core.setup import ExperimentSetup
from scara_smc.core.trajectory import PathSample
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

    def apply(self, torque) -> Vec2:
        """The command of the current sample: held and integrated over the next period
        (``advance``), except after the run's last sample, where nothing follows (zero
        torque held, nothing integrated)."""
        if self.sample + 1 >= self.setup.samples:
            return (0.0, 0.0)
        return self.advance(torque)


class LoopPlant(Protocol):
    """What the closed loop steps: PlantSide, or the plant node's loop driven as the node
    drives it (the tests)."""

    ops: Any
    state: ArmState

    def read(self) -> tuple[Vec2, Vec2]: ...

    def apply(self, torque) -> Vec2: ...


@dataclass(frozen=True)
class LoopSample:
    """Sample k of a run, as the loop stepped it.

    t: t_k, s. state: the true joint state at t_k (rad, rad/s). measured: the encoders'
    (q, q') the law read. setpoint: x_d(t_k), x_d'(t_k) (m, m/s). output: the law's e, sigma,
    F and tau. applied: the torque the plant held over [t_k, t_k+1) after saturation, N m
    (zero after the last sample). Floats for one arm, arrays of one element per run else.
    """

    k: int
    t: float
    state: ArmState
    measured: tuple[Vec2, Vec2]
    setpoint: PathSample
    output: ControlOutput
    applied: Vec2


Observer = Callable[[LoopSample], None]


class ClosedLoop:
    """The plant side, the setpoints of ``setup.path`` and ``law`` (named ``name`` in its
    failures), from sample 0 to setup.samples - 1. ``plant``: what to step instead of a
    fresh PlantSide(setup, runs, compiled)."""

    def __init__(self, setup: ExperimentSetup, law: ControlLaw, name: str,
                 runs: int | None = None, compiled: bool | None = None,
                 plant: LoopPlant | None = None) -> None:
        self.setup = setup
        self.plant: LoopPlant = plant if plant is not None else PlantSide(setup, runs, compiled)
        self.law, self.name = law, name
        self._law_state = law.initial_state()
        self.sample = 0

    @property
    def finished(self) -> bool:
        return self.sample >= self.setup.samples

    def step(self) -> LoopSample:
        """Sample ``sample``: read, control (LawFailure for a law's bad output), apply."""
        k, ops = self.sample, self.plant.ops
        state = self.plant.state
        q, qd = self.plant.read()
        t = self.setup.sample_time(k)
        setpoint = self.setup.path.sample(t)
        output, self._law_state = checked_step(
            self.law, self.name, self._law_state,
            LawInputs(joint_trig(q, ops), qd, setpoint.position, setpoint.velocity,
                      self.setup.period), k, ops)
        applied = self.plant.apply(output.torque)
        self.sample += 1
        return LoopSample(k, t, state, (q, qd), setpoint, output, applied)

    def run(self, *observers: Observer,
            progress: Callable[[int, int], None] | None = None) -> None:
        """Step to the end, each sample to every observer; ``progress(k, samples)`` after
        each sample."""
        while not self.finished:
            sample = self.step()
            for observe in observers:
                observe(sample)
            if progress is not None:
                progress(self.sample, self.setup.samples)
