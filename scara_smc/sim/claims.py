"""The paper's claims, judged on one run against the bounds of config/claims.yaml.

1. Smooth control (Sec. V: "the resulting control signals are smooth, unlike the
   conventional sliding mode controllers"): the run's torque variation after a short moving
   average (core.metrics.smoothed_variation_rate, summed over both joints) is at most
   ``smooth_control.max_variation_ratio`` of that of the sign-function law (sign_smc, the
   conventional law on the same sliding manifold), simulated with the run's parameters.
2. Tracking (Sec. IV: "satisfactory for most trajectory control applications"): the true
   tip's error |e| has RMS <= ``tracking.max_rms_error`` and max <= ``tracking.max_error``.
3. Robustness (Sec. I: "the robustness properties of sliding mode systems", with the
   nominal inertia Mn as the only model): the run's law and gains, simulated on a plant with
   ``robustness.payload_mass`` at the tip and on one with ``robustness.friction_scale`` x the
   Coulomb friction (the law is not told), keep max |e| <= ``robustness.max_error``.

The references are simulations (scara_smc.sim.simulate, ROS-free, about 0.1 s each), so a
real-time run is compared with the lock-step model of the same parameters.
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from functools import lru_cache
from typing import IO, Any, Mapping

from scara_smc.core.laws import LawFailure
from scara_smc.install import package_yaml
from scara_smc.params.definitions import NODE_NAMES
from scara_smc.params.node_parameters import (
    ControllerNodeParameters,
    PlantNodeParameters,
    TrajectoryNodeParameters,
)

CLAIMS_FILE = 'claims.yaml'
REFERENCE_LAW = 'sign_smc'


@dataclass(frozen=True)
class Verdict:
    """One claim: what it says, what this run shows, the bound, and whether it holds."""

    claim: str
    evidence: str
    bound: str
    holds: bool

    def as_dict(self) -> dict[str, Any]:
        return {'claim': self.claim, 'evidence': self.evidence, 'bound': self.bound,
                'holds': self.holds}


@lru_cache(maxsize=None)
def bounds() -> dict[str, dict[str, float]]:
    """config/claims.yaml."""
    return package_yaml(CLAIMS_FILE)


def _with(values: Mapping[str, Mapping[str, Any]], node: str, **changes) -> dict:
    copy = {name: dict(node_values) for name, node_values in values.items()}
    copy[node].update(changes)
    return copy


def _simulated(values) -> dict[str, Any]:
    from scara_smc.sim.simulate import experiment_metrics, simulate
    return experiment_metrics(simulate(values)).as_dict()


def reference_values(values: Mapping[str, Mapping[str, Any]],
                     limits: Mapping[str, Mapping[str, float]]) -> dict[str, dict]:
    """The parameters of the three reference simulations, by name: the sign-function law on
    the run's plant ('sign_smc'), and the run's law on a plant with more payload ('payload')
    or more Coulomb friction ('friction')."""
    robust = limits['robustness']
    plant = PlantNodeParameters.from_values(values['plant'])
    return {
        REFERENCE_LAW: _with(values, 'controller', control_law=REFERENCE_LAW),
        'payload': _with(values, 'plant',
                         payload_mass=plant.payload_mass + robust['payload_mass']),
        'friction': _with(values, 'plant',
                          friction_scale=plant.friction_scale * robust['friction_scale']),
    }


class ReferencesRefused(ValueError):
    """A run too long for the reference simulations: the claims are not judged."""


def references(values: Mapping[str, Mapping[str, Any]],
               limits: Mapping[str, Mapping[str, float]] | None = None) -> dict[str, dict]:
    """The metrics (ExperimentMetrics.as_dict()) of each reference simulation, by name;
    ReferencesRefused, before any runs, for a run longer than references.max_samples."""
    limits = limits or bounds()
    from scara_smc.params import build
    plant = PlantNodeParameters.from_values(values['plant'])
    trajectory = TrajectoryNodeParameters.from_values(values['trajectory'])
    samples = build.sample_count(plant.period, build.path(trajectory.path).duration) + 1
    bound = int(limits['references']['max_samples'])
    if samples > bound:
        raise ReferencesRefused(
            f'the run is {samples} samples, more than the {bound} the reference simulations '
            f'take (references.max_samples in {CLAIMS_FILE})')
    return {name: _simulated(run_values)
            for name, run_values in reference_values(values, limits).items()}


def _question(values: Mapping[str, Mapping[str, Any]],
              limits: Mapping[str, Mapping[str, float]] | None) -> str:
    """What a ReferenceJob is asked (JSON): the values of the simulated nodes, the limits."""
    return json.dumps({'values': {node: values[node] for node in NODE_NAMES},
                       'limits': limits or bounds()}, sort_keys=True)


class ReferenceJob:
    """``references(values, limits)`` computed in a process of its own, started at once, so
    the report reads its bag and draws its figures meanwhile (about 1 s of simulations);
    ``result()`` waits for it. The process is in a session of its own, so a Ctrl-C at the
    terminal reaches only the tool that started it, which ends it (``close``)."""

    def __init__(self, values: Mapping[str, Mapping[str, Any]],
                 limits: Mapping[str, Mapping[str, float]] | None = None) -> None:
        self.question = _question(values, limits)
        self._errors = tempfile.TemporaryFile(mode='w+')  # read only when the process failed
        self._process = subprocess.Popen(
            [sys.executable, '-m', __name__], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=self._errors, start_new_session=True, text=True)
        question, answers = self._process.stdin, self._process.stdout
        assert question is not None and answers is not None  # pipes
        self._answers: IO[str] = answers
        with question:  # a few kB: the pipe takes it without waiting
            question.write(self.question)
        self._answer: dict[str, dict] | None = None

    def answers(self, values: Mapping[str, Mapping[str, Any]],
                limits: Mapping[str, Mapping[str, float]] | None = None) -> bool:
        """Whether this job was asked for these values and limits."""
        return self.question == _question(values, limits)

    def result(self) -> dict[str, dict]:
        """The references; RuntimeError with the process's last words when it failed."""
        if self._answer is None:
            out = self._answers.read()
            if self._process.wait() != 0:
                self._errors.seek(0)
                last = (self._errors.read().strip().splitlines()
                        or [f'exit {self._process.returncode}'])[-1]
                raise RuntimeError(f'the reference simulations failed: {last}')
            self._answer = json.loads(out)
        return self._answer

    def close(self) -> None:
        """End the process if it still runs (the result is not wanted)."""
        if self._process.poll() is None:
            self._process.kill()
        self._process.wait()
        self._answers.close()
        self._errors.close()

    def __enter__(self) -> ReferenceJob:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


def judge(run: Mapping[str, Any], values: Mapping[str, Mapping[str, Any]],
          limits: Mapping[str, Mapping[str, float]] | None = None,
          simulated: Mapping[str, Mapping[str, Any]] | None = None) -> list[Verdict]:
    """The verdicts on the run whose metrics are ``run`` (RunMetrics.as_dict()) and whose
    parameters are ``values`` (per node); ``simulated``: references(values, limits), computed
    here when not given."""
    limits = limits or bounds()
    simulated = simulated if simulated is not None else references(values, limits)
    law = ControllerNodeParameters.from_values(values['controller']).control_law
    verdicts = []

    smooth = limits['smooth_control']
    reference = simulated[REFERENCE_LAW]
    ours = sum(run['torque_smoothed_variation_Nm_per_s'])
    theirs = sum(reference['torque_smoothed_variation_Nm_per_s'])
    ratio = ours / theirs if theirs > 0 else float('inf')
    share = run['torque_power_share_above_cutoff']
    reference_share = reference['torque_power_share_above_cutoff']
    verdicts.append(Verdict(
        f'smooth control: {law} against {REFERENCE_LAW} on the same manifold',
        f'smoothed torque variation {ours:.0f} against {theirs:.0f} N m/s '
        f'(ratio {ratio:.2f}); power above {run["high_frequency_cutoff_Hz"]:g} Hz '
        f'{share[0]:.0%}/{share[1]:.0%} against {reference_share[0]:.0%}/'
        f'{reference_share[1]:.0%}',
        f'ratio <= {smooth["max_variation_ratio"]:g}', ratio <= smooth['max_variation_ratio']))

    tracking = limits['tracking']
    rms, worst = run['tracking_error_m']['rms'], run['tracking_error_m']['max']
    verdicts.append(Verdict(
        'tracking: satisfactory for most trajectory control applications',
        f'tip error RMS {rms * 1e3:.2f} mm, max {worst * 1e3:.2f} mm',
        f'RMS <= {tracking["max_rms_error"] * 1e3:g} mm, max <= '
        f'{tracking["max_error"] * 1e3:g} mm',
        rms <= tracking['max_rms_error'] and worst <= tracking['max_error']))

    robust = limits['robustness']
    payload = simulated['payload']['tracking_error_m']['max']
    friction = simulated['friction']['tracking_error_m']['max']
    verdicts.append(Verdict(
        'robustness: a plant the law is not told about (simulated)',
        f'max tip error {payload * 1e3:.2f} mm with {robust["payload_mass"]:g} kg more payload, '
        f'{friction * 1e3:.2f} mm with {robust["friction_scale"]:g}x the friction',
        f'max <= {robust["max_error"] * 1e3:g} mm each',
        payload <= robust['max_error'] and friction <= robust['max_error']))
    return verdicts


def table_lines(verdicts: list[Verdict]) -> list[str]:
    """The verdicts as a Markdown table."""
    lines = ['| claim | this run | bound (config/claims.yaml) | verdict |', '|---|---|---|---|']
    lines += [f'| {v.claim} | {v.evidence} | {v.bound} | '
              f'{"holds" if v.holds else "**does not hold**"} |' for v in verdicts]
    return lines


def _answer() -> None:
    """The ReferenceJob's process: the question (JSON) on stdin, the references on stdout."""
    question = json.load(sys.stdin)
    try:
        answer = references(question['values'], question['limits'])
    except (LawFailure, ReferencesRefused) as error:  # its one line: the job's last words
        print(error, file=sys.stderr)
        raise SystemExit(1) from None
    json.dump(answer, sys.stdout)


if __name__ == '__main__':
    _answer()
