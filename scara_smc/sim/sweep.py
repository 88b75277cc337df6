"""Gain sweeps: many closed-loop runs of the experiment stepped together.

Every run shares the plant, path and encoder of the parameter values and has its own gains.
The plant's half of the loop (closed_loop.PlantSide: encoders, amplifiers, dynamics) and the
law (its ``step``) run with ARRAY arithmetic the code the one-run simulator runs on floats;
the arms' dynamics, most of the cost, run compiled from the same functions, one run on
floats at a time (scara_smc.sim.compiled), when numba is installed. A run of the sweep is the
run simulate() makes with those gains (up to the last bit of numpy's trigonometry in the
law). Every law of core.laws can be swept.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, Callable, Mapping

import numpy as np

from scara_smc.core.arithmetic import ARRAY
from scara_smc.core.arm import forward_kinematics
from scara_smc.params import build
from scara_smc.params.node_parameters import ControllerNodeParameters, PlantNodeParameters
from scara_smc.sim.closed_loop import ClosedLoop, LoopSample

# plant-side parameters a sweep may vary per run (robustness studies); pairs take one value
# for both joints or axes, or a (runs, 2) array
VARIABLE_PLANT_PARAMETERS = ('payload_mass', 'friction_scale', 'tip_disturbance_force',
                             'encoder_counts_per_revolution', 'measurement_delay_samples',
                             'coulomb_friction', 'torque_limits')
# these are stepped together only when they are equal (a delay line is one length)
ONE_VALUE_PER_CHUNK = ('measurement_delay_samples',)


@dataclass
class SweepResult:
    """Per run (arrays of shape (runs,)): RMS and max Cartesian error of the true tip (m),
    torque total variation per second summed over both joints (N m/s). ``gains``: each gain
    of the law per run, shape (runs, 2) for a pair, (runs,) for a scalar; ``plant``: the
    plant-side parameters varied per run."""

    gains: dict[str, np.ndarray]
    rms_error: np.ndarray
    max_error: np.ndarray
    torque_variation: np.ndarray
    plant: dict[str, np.ndarray] = field(default_factory=dict)

    def take(self, index) -> SweepResult:
        """The runs ``index`` (a slice or an index array)."""
        return SweepResult({k: v[index] for k, v in self.gains.items()}, self.rms_error[index],
                           self.max_error[index], self.torque_variation[index],
                           {k: v[index] for k, v in self.plant.items()})


def concatenate(parts: list[SweepResult], order: np.ndarray | None = None) -> SweepResult:
    """The runs of ``parts`` one after the other; ``order``: where each run goes."""
    def join(arrays):
        joined = np.concatenate(arrays)
        if order is None:
            return joined
        result = np.empty_like(joined)
        result[order] = joined
        return result
    first = parts[0]
    return SweepResult({k: join([p.gains[k] for p in parts]) for k in first.gains},
                       join([p.rms_error for p in parts]), join([p.max_error for p in parts]),
                       join([p.torque_variation for p in parts]),
                       {k: join([p.plant[k] for p in parts]) for k in first.plant})


def plant_arrays(base: Mapping[str, Any], plant: Mapping[str, Any],
                 runs: int) -> dict[str, Any]:
    """Plant-side values with ``plant`` per run: scalars as (runs,) arrays, pairs as two
    (runs,) arrays (from one value per run or a (runs, 2) array). ValueError naming a
    parameter that cannot vary."""
    result: dict[str, Any] = {}
    for name, value in plant.items():
        if name not in VARIABLE_PLANT_PARAMETERS:
            raise ValueError(f'sweep: {name} cannot vary per run; these can: '
                             + ', '.join(VARIABLE_PLANT_PARAMETERS))
        value = np.asarray(value)
        if isinstance(base[name], (list, tuple)):
            pair = value if value.ndim == 2 else np.stack([value, value], axis=1)
            result[name] = [np.broadcast_to(pair[:, 0], (runs,)),
                            np.broadcast_to(pair[:, 1], (runs,))]
        elif name in ONE_VALUE_PER_CHUNK:
            if len(np.unique(value)) > 1:
                raise ValueError(f'sweep: {name} must be one value per call (split_runs '
                                 'groups the runs by it)')
            result[name] = value.flat[0].item()
        else:
            result[name] = np.broadcast_to(value, (runs,))
    return result


def run_count(gains: Mapping[str, Any], plant: Mapping[str, Any] | None) -> int:
    """Runs of a sweep: the length of any per-run table of ``gains`` or ``plant``."""
    return len(np.asarray(next(iter({**gains, **(plant or {})}.values()))))


def split_runs(runs: int, plant: Mapping[str, Any] | None = None,
               chunk_runs: int | None = None) -> list[np.ndarray]:
    """Index arrays of the runs, in chunks of at most ``chunk_runs`` that share every
    ONE_VALUE_PER_CHUNK parameter of ``plant``."""
    keys = np.zeros(runs, int)
    for name in ONE_VALUE_PER_CHUNK:
        if plant and name in plant:
            _, inverse = np.unique(np.asarray(plant[name]), return_inverse=True)
            keys = keys * (inverse.max() + 1) + inverse
    chunks: list[np.ndarray] = []
    for key in np.unique(keys):
        index = np.flatnonzero(keys == key)
        size = chunk_runs or len(index)
        chunks.extend(index[i:i + size] for i in range(0, len(index), size))
    return chunks


def _rows(table: Mapping[str, Any], index: np.ndarray) -> dict[str, np.ndarray]:
    return {name: np.asarray(value)[index] for name, value in table.items()}


def sweep_runs(values: Mapping[str, Mapping[str, Any]], law: str, gains: Mapping[str, Any],
               plant: Mapping[str, Any] | None = None, chunk_runs: int | None = None,
               run_chunks: Callable | None = None,
               progress: Callable[[int, int], None] | None = None,
               compiled: bool | None = None) -> SweepResult:
    """sweep() over runs that may differ in a ONE_VALUE_PER_CHUNK parameter, in chunks.

    ``run_chunks(calls)`` runs a list of sweep() keyword arguments and yields (index, result)
    as each finishes (scara_smc.sim.distributed runs them on a Dask cluster); by default they run
    here, one after the other. ``progress(done, total)`` counts runs; ``compiled`` as sweep().
    """
    runs = run_count(gains, plant)
    chunks = split_runs(runs, plant, chunk_runs)
    calls = [dict(values=values, law=law, gains=_rows(gains, index),
                  plant=_rows(plant or {}, index), compiled=compiled) for index in chunks]
    run_chunks = run_chunks or (lambda calls: ((i, sweep(**c)) for i, c in enumerate(calls)))
    parts: dict[int, SweepResult] = {}
    for i, part in run_chunks(calls):
        parts[i] = part
        if progress is not None:
            progress(sum(len(chunks[j]) for j in parts), runs)
    return concatenate([parts[i] for i in range(len(chunks))], np.concatenate(chunks))


def gain_arrays(base, gains: Mapping[str, Any], runs: int) -> dict[str, np.ndarray]:
    """Every gain of ``base`` (a law's Gains) per run: ``gains[name]`` where given, else the
    base value; shape (runs, 2) for pairs, (runs,) for scalars."""
    unknown = set(gains) - {f.name for f in fields(base)}
    if unknown:
        raise ValueError(f'sweep: {", ".join(sorted(unknown))} not gains of '
                         f'{type(base).__module__.rsplit(".", 1)[-1]}')
    result = {}
    for f in fields(base):
        value = np.asarray(getattr(base, f.name), float)
        shape = (runs, *value.shape)
        result[f.name] = np.array(np.broadcast_to(
            np.asarray(gains.get(f.name, value), float).reshape(-1, *value.shape), shape))
    return result


def _as_gains(gains_type, arrays: Mapping[str, np.ndarray]):
    """A law's Gains whose fields hold one array element per run (pairs as two arrays)."""
    return gains_type(**{name: (value[:, 0], value[:, 1]) if value.ndim == 2 else value
                         for name, value in arrays.items()})


def sweep(values: Mapping[str, Mapping[str, Any]], law: str, gains: Mapping[str, Any],
          progress: Callable[[int, int], None] | None = None,
          plant: Mapping[str, Any] | None = None,
          compiled: bool | None = None) -> SweepResult:
    """Run the experiment once per row of ``gains`` (and of ``plant``).

    ``gains`` maps gain names of ``law`` (e.g. 'update_gain') to arrays of shape (runs, 2)
    (or (runs,) for a scalar gain); gains not given keep their values from
    ``values['controller']``. ``plant`` maps VARIABLE_PLANT_PARAMETERS to one value per run
    (the controller is not told: it keeps its nominal model). ``progress(k, samples)``.
    """
    if law not in build.LAWS:
        raise ValueError(f'sweep: unknown law {law!r}; choose from {", ".join(build.LAWS)}')
    controller_values = values['controller']
    varied = dict(plant or {})
    runs = run_count(gains, varied)
    base = build.law_gains(controller_values, law)
    g = gain_arrays(base, gains, runs)
    control = build.control_law(ControllerNodeParameters.from_values(controller_values),
                                _as_gains(type(base), g), law)
    setup = build.experiment_setup(PlantNodeParameters.from_values(
        {**values['plant'], **plant_arrays(values['plant'], varied, runs)}))
    loop = ClosedLoop(setup, control, law, runs, compiled)
    measured = _SweepCosts(setup.plant.arm, runs)
    loop.run(measured, progress=progress)
    duration = (setup.samples - 1) * setup.period
    return SweepResult(g, np.sqrt(measured.squared / setup.samples), measured.worst,
                       measured.variation / duration,
                       {name: np.asarray(value) for name, value in varied.items()})


class _SweepCosts:
    """An observer of the loop that sums each run's costs: sum |e|^2 and max |e| of the true
    tip (m), and the commanded torque's total variation sum |tau(k) - tau(k-1)| (N m)."""

    def __init__(self, arm, runs: int) -> None:
        self.arm = arm
        self.squared, self.worst, self.variation = np.zeros(runs), np.zeros(runs), np.zeros(runs)
        self._previous_torque: Any = None  # tau(k - 1), arrays per run

    def __call__(self, sample: LoopSample) -> None:
        position = sample.setpoint.position
        tip = forward_kinematics(self.arm, sample.state.q, ARRAY)
        error = np.hypot(position[0] - tip[0], position[1] - tip[1])
        self.squared += error * error
        np.maximum(self.worst, error, out=self.worst)
        torque, previous = sample.output.torque, self._previous_torque
        if previous is not None:
            self.variation += (np.abs(torque[0] - previous[0])
                               + np.abs(torque[1] - previous[1]))
        self._previous_torque = torque


def pareto_front(costs: np.ndarray) -> np.ndarray:
    """Boolean mask of the non-dominated rows of ``costs`` (n, m), every column minimised.

    A row is dominated when another is no worse in every column and better in one.
    """
    costs = np.asarray(costs, float)
    keep = np.ones(len(costs), bool)
    for i, row in enumerate(costs):
        if keep[i]:
            dominated = np.all(costs >= row, axis=1) & np.any(costs > row, axis=1)
            keep &= ~dominated
    return keep
