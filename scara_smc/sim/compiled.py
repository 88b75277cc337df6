"""The arm's dynamics compiled with numba from the core's own source, for sweeps.

core.dynamics is written once, as arithmetic on its inputs with an ``ops`` namespace
(core.arithmetic) for what arithmetic cannot do. The plant node runs it on floats (SCALAR).
A sweep can run it on numpy arrays (ARRAY), one array operation per formula for all runs,
which costs a Python call and a pass over memory per operation. Here the same functions are
compiled by numba for one arm on floats and called in a loop over the runs, in parallel on
every CPU (scara_smc.sim.numba_kernel): no formula is written again, and each run gets the
floating-point operations of the one-arm plant but for the elbow's cos and sin inside an
RK4 sub-step, which come from the sub-step's start by angle addition
(core.arithmetic.CompiledArithmetic): equal to rounding, and 1.7x faster here.

The compiled code is cached on disk (numba_kernel.cache_directory) under a digest of the
sources it is compiled from. ``available()`` says whether numba can be imported; without it
sweeps step arrays with ARRAY (slower, the same results to rounding).
"""
from __future__ import annotations

import importlib.util
import math
import time

import numpy as np

from scara_smc.core import arithmetic
from scara_smc.core.arm import ArmParameters
from scara_smc.core.dynamics import ArmState, PlantParameters


def available() -> bool:
    """Whether numba is installed (the compiled plant's only dependency)."""
    return importlib.util.find_spec('numba') is not None


def resolve(compiled: bool | None, asked_as: str = 'compiled=True') -> bool:
    """Whether to step compiled dynamics: ``compiled``, or when numba is installed if None.
    ValueError naming ``asked_as`` (how the caller's user asked for them) when they were
    asked for and numba is not installed."""
    if compiled is None:
        return available()
    if compiled and not available():
        raise ValueError(f'{asked_as} needs numba (pip install numba)')
    return compiled


class CompiledDynamics:
    """dynamics.step for ``runs`` arms at once, each run on floats in compiled code.

    The plant's parameters may be floats (shared) or arrays with one element per run, as in
    a sweep's PlantParameters. They are packed into a table of one row per run when they
    change; the tip force, which a disturbance changes in time, at every step.
    """

    def __init__(self, runs: int) -> None:
        from scara_smc.sim import numba_kernel  # compiles, or loads the cached code
        self.runs = runs
        self._advance = numba_kernel.advance_runs
        self._packed: tuple | None = None
        self._columns = numba_kernel.plant_columns
        self._table = np.empty((runs, numba_kernel.TABLE_WIDTH))
        self._tip_force = np.empty((runs, 2))

    def _table_of(self, plant: PlantParameters) -> np.ndarray:
        key = (plant.arm, plant.coulomb_friction, plant.torque_limits)
        if self._packed is None or any(a is not b for a, b in zip(key, self._packed)):
            for j, column in enumerate(self._columns(plant)):
                self._table[:, j] = column
            self._packed = key
        return self._table

    def step(self, plant: PlantParameters, state: ArmState, torque_command,
             duration: float) -> tuple[ArmState, tuple[np.ndarray, np.ndarray]]:
        """dynamics.step(plant, state, torque_command, duration, ARRAY), compiled."""
        table = self._table_of(plant)
        self._tip_force[:, 0], self._tip_force[:, 1] = plant.tip_force
        shape = (self.runs,)
        q1, q2, v1, v2, tau1, tau2 = (
            np.ascontiguousarray(np.broadcast_to(value, shape), dtype=float)
            for value in (*state.q, *state.qd, *torque_command))
        out = self._advance(arithmetic.COMPILED, table, self._tip_force, int(plant.substeps),
                            float(duration), q1, q2, v1, v2, tau1, tau2)
        return ArmState((out[0], out[1]), (out[2], out[3])), (out[4], out[5])


def warm_up() -> float:
    """Compile (or load from the disk cache) now; the seconds it took."""
    started = time.perf_counter()
    plant = PlantParameters(ArmParameters(1.0, 0.5, 0.1, 1.0, 1.0), (0.0, 0.0), (1.0, 1.0), 1)
    CompiledDynamics(1).step(plant, ArmState((0.0, math.pi / 2), (0.0, 0.0)), (0.0, 0.0),
                             1e-3)
    return time.perf_counter() - started
