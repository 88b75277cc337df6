"""Robustness studies: every law with its configured gains against many plants.

The plant-side parameters of sweep.VARIABLE_PLANT_PARAMETERS are drawn per run (uniform in
[low, high], seeded, or on a grid), the controller keeps its nominal model, and the
distribution of tracking error and torque variation is compared law by law: the paper's
claim that the chattering-free law is robust to the plant, measured at scale.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from scara_smc.params import definitions, errors, parameters
from scara_smc.sim.sweep import VARIABLE_PLANT_PARAMETERS, SweepResult, sweep_runs

INTEGER_PARAMETERS = ('encoder_counts_per_revolution', 'measurement_delay_samples')
QUANTILES = (0.5, 0.9, 1.0)


@dataclass(frozen=True)
class Variation:
    """One plant-side parameter drawn in [low, high] (both ends allowed by its definition)."""

    name: str
    low: float
    high: float


def parse_variation(text: str) -> Variation:
    """'payload_mass=0:2' -> Variation; ParameterError naming the parameter or the rule."""
    name, sep, bounds = text.partition('=')
    low, colon, high = bounds.partition(':')
    if not (sep and colon):
        raise errors.ParameterError(f"--vary {text}: expected NAME=LOW:HIGH")
    if name not in VARIABLE_PLANT_PARAMETERS:
        raise errors.ParameterError(
            f"--vary {text}: '{name}' cannot vary; these can: "
            + ', '.join(VARIABLE_PLANT_PARAMETERS) + parameters.closest(
                name, VARIABLE_PLANT_PARAMETERS))
    try:
        variation = Variation(name, float(low), float(high))
    except ValueError:
        raise errors.ParameterError(f'--vary {text}: LOW and HIGH must be numbers') from None
    if variation.low > variation.high:
        raise errors.ParameterError(f'--vary {text}: LOW is above HIGH')
    definition = definitions.definitions()[name]
    for end in (variation.low, variation.high):
        value = _typed(name, end)
        value = np.asarray(value).item()
        definition.check([value, value] if definition.is_array else value)
    return variation


def _typed(name: str, value):
    return np.rint(value).astype(int) if name in INTEGER_PARAMETERS else np.asarray(value, float)


def draw(variations: list[Variation], samples: int, seed: int,
         grid: int | None = None) -> dict[str, np.ndarray]:
    """Per run values: ``samples`` uniform draws (seeded), or ``grid`` points per parameter
    in every combination."""
    if grid:
        axes = [np.linspace(v.low, v.high, grid) for v in variations]
        points = np.array(list(itertools.product(*axes))).reshape(-1, len(variations))
    else:
        rng = np.random.default_rng(seed)
        points = np.column_stack([rng.uniform(v.low, v.high, samples) for v in variations])
    return {v.name: _typed(v.name, points[:, i]) for i, v in enumerate(variations)}


def study(values: Mapping[str, Mapping[str, Any]], laws: list[str],
          plants: Mapping[str, np.ndarray], chunk_runs: int | None = None,
          run_chunks: Callable | None = None,
          progress: Callable[[int, int], None] | None = None,
          compiled: bool | None = None) -> dict[str, SweepResult]:
    """Every law in ``laws`` against every plant of ``plants``, by law (``compiled``: as
    sweep.sweep)."""
    runs = len(next(iter(plants.values())))
    done: dict[str, int] = {}

    def counted(law):
        def report(finished: int, _: int) -> None:
            done[law] = finished
            if progress is not None:
                progress(sum(done.values()), runs * len(laws))
        return report
    return {law: sweep_runs(values, law, {}, plants, chunk_runs, run_chunks, counted(law),
                            compiled) for law in laws}


def quantiles(results: Mapping[str, SweepResult]) -> dict[str, dict[str, list[float]]]:
    """Per law: RMS error, max error (m) and torque variation (N m/s) at QUANTILES."""
    return {law: {'rms_error': np.quantile(r.rms_error, QUANTILES).tolist(),
                  'max_error': np.quantile(r.max_error, QUANTILES).tolist(),
                  'torque_variation': np.quantile(r.torque_variation, QUANTILES).tolist()}
            for law, r in results.items()}
