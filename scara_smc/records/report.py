"""metrics.json and report.md of a run from its bag: the metrics, the loop's verdict from the
bag (what the arm did), the paper's claims and the figures (records.figures)."""
from __future__ import annotations

import contextlib
import json
from pathlib import Path
from typing import Any

import yaml

from scara_smc.names import CONTROLLER_LOOP, PLANT_LOOP
from scara_smc.params import parameters
from scara_smc.params.node_parameters import PlantNodeParameters
from scara_smc.records.bag_analysis import (
    ExperimentRecord,
    assumed_parameters,
    read_record,
    record_metrics,
    record_parameters,
    tracking_error_max,
)
from scara_smc.records.bag_reading import BagError
from scara_smc.records.figures import (
    ANIMATION,
    FIGURES,
    FiguresBeside,
    write_animation,
    write_path_figure,
)
from scara_smc.records.files import (
    write_text_atomically,
)
from scara_smc.sim import claims


def summary_lines(m: dict[str, Any]) -> list[str]:
    """A few lines of the metrics, in mm, N and N m."""
    tracking, cruise = m['tracking_error_m'], m['tracking_error_cruise_m']
    return [
        f"tracking error |e|: RMS {tracking['rms'] * 1e3:.3f} mm, max {tracking['max'] * 1e3:.3f}"
        f" mm; cruise RMS {cruise['rms'] * 1e3:.3f} mm, max {cruise['max'] * 1e3:.3f} mm",
        'peak |F|: {:.1f}, {:.1f} N   peak |tau|: {:.2f}, {:.2f} N m'.format(
            *m['peak_abs_force_N'], *m['peak_abs_torque_Nm']),
        'chattering: torque total variation {:.0f}, {:.0f} N m/s; power above {:g} Hz '
        '{:.1%}, {:.1%}'.format(*m['torque_total_variation_Nm_per_s'],
                                m['high_frequency_cutoff_Hz'],
                                *m['torque_power_share_above_cutoff']),
        'beside the encoder\'s ringing: p99 |tau| {:.2f}, {:.2f} N m; smoothed torque '
        'variation {:.0f}, {:.0f} N m/s'.format(*m['p99_abs_torque_Nm'],
                                               *m['torque_smoothed_variation_Nm_per_s']),
    ]


def bag_loop_failures(record, values) -> list[str]:
    """loop_criteria.* against the plant's last status in the bag and the tracking error
    measured from the bag's setpoints and joint states (tracking_error_max)."""
    from scara_smc.rt.loop_verdict import LoopCriteria, loop_failures, reported_runaways
    runaway = reported_runaways({PLANT_LOOP: record.plant_loop,
                                 CONTROLLER_LOOP: record.controller_loop})
    # a bag of an older run may predate loop_criteria: the package's values then
    plant = {**parameters.graph_values()['plant'], **values['plant']}
    return loop_failures(LoopCriteria.of(plant),
                         PlantNodeParameters.from_values(plant).time_mode == 'real_time',
                         record.plant_loop, tracking_error_max(record, values), runaway)


def run_name(bag: Path) -> str:
    """The run's name: its folder's for a bag in the experiment's layout (RUN/bag), else
    the bag folder's own."""
    return bag.resolve().parent.name if bag.name == 'bag' else bag.name


def write_report(bag: Path, out: Path, files=(), overrides=None,
                 extra: dict[str, Any] | None = None, animation: bool = True,
                 animation_speed: float = 1.0,
                 references: claims.ReferenceJob | None = None,
                 record: ExperimentRecord | None = None) -> dict[str, Any]:
    """Figures, the animation (unless ``animation`` is false), metrics.json and report.md for
    ``bag`` in ``out``; returns the metrics (with the time each part took). ``record``: the
    bag already read (experiment reads it once, for its verdict). ``references``:
    the claims' reference simulations already started for the run's values (as
    ``experiment`` does when the loop ends); started here, beside the figures, otherwise or
    when the bag's values are not the ones it was started for."""
    import time
    out.mkdir(parents=True, exist_ok=True)
    began = started = time.perf_counter()
    record = read_record(bag) if record is None else record
    values = record_parameters(record, files, overrides)
    try:
        result = record_metrics(record, values).as_dict()
    except ValueError as error:  # too few answered samples for any figure
        raise BagError(f'{bag}: {error}') from None
    result['samples'] = int(len(record.t))
    result['message_counts'] = record.counts
    result['problems'] = record.problems
    result['assumed_parameters'] = assumed_parameters(record)
    result.update(extra or {})
    result['loop_failures'] = (result['run'].get('loop_failures', [])
                               if 'run' in result else bag_loop_failures(record, values))
    # complete: nothing missing or changed and a loop that held
    result['complete'] = not record.problems and not result['loop_failures']
    timing = {'read_and_metrics_s': time.perf_counter() - started}
    result['report_timing'] = timing
    with contextlib.ExitStack() as stack:
        if references is None or not references.answers(values):
            references = stack.enter_context(claims.ReferenceJob(values))
        # the small result first: a disk that fills with the figures leaves the metrics
        write_text_atomically(out / 'metrics.json', json.dumps(result, indent=2) + '\n')
        started = time.perf_counter()
        beside = stack.enter_context(FiguresBeside(record, values, out))
        frames = 0
        if animation:
            frames = write_animation(record, values, out / ANIMATION, animation_speed)
            timing['animation_s'] = time.perf_counter() - started
        figures = [write_path_figure(record, values, out), *beside.result()]
        timing['figures_s'] = time.perf_counter() - started  # beside the animation
        started = time.perf_counter()
        try:
            verdicts = claims.judge(result, values, simulated=references.result())
            claims_failure = ''
        except RuntimeError as error:  # (a law that fails in the references: one line)
            verdicts, claims_failure = [], str(error)
        timing['claims_wait_s'] = time.perf_counter() - started
    timing['total_s'] = time.perf_counter() - began  # (the figures overlap the animation)
    result['claims'] = [verdict.as_dict() for verdict in verdicts]
    result['claims_failure'] = claims_failure  # '' when judged
    write_text_atomically(out / 'metrics.json', json.dumps(result, indent=2) + '\n')
    lines = [f'# Experiment report: {run_name(bag)}', '']
    if result['loop_failures']:
        lines += ['**The loop failed**: ' + '; '.join(result['loop_failures']), '']
    lines += [
             f'Bag: `{bag}` ({result["samples"]} samples, '
             f'{record.t[-1]:.3f} s). Metrics: `metrics.json`.', '']
    if record.problems:
        lines += ['**Not a clean run**: the metrics below describe what was recorded, not the '
                  'experiment as configured.', '']
        lines += [f'- {problem}' for problem in record.problems] + ['']
    lines += [f'- {line}' for line in summary_lines(result)]
    claims_lines = (claims.table_lines(verdicts) if not claims_failure else
                    [f'**Not judged**: {claims_failure}'])
    lines += ['', "## The paper's claims", '', *claims_lines, '',
              'The references (sign_smc, the perturbed plants) are simulations with this '
              "run's parameters; the bounds are the package's reading of the paper's words "
              '(scara_smc/sim/claims.py).']
    lines += ['', '## Figures', '']
    if frames:
        lines += [f'![The run, animated ({animation_speed:g}x real time, {frames} frames)]'
                  f'({ANIMATION})', '']
    for figure in figures:
        lines += [f'![{FIGURES[figure.name]}]({figure.name})', '']
    loop = (f"the loop {result['run']['wall_time_s']:.2f} s; "
            if 'wall_time_s' in result.get('run', {}) else '')
    lines += [f'Timing: {loop}report: ' + ', '.join(
        f"{k.removesuffix('_s').replace('_', ' ')} {v:.2f} s" for k, v in timing.items()), '']
    lines += ['## Messages per topic', '', '| topic | messages |', '|---|---|']
    lines += [f'| `{topic}` | {count} |' for topic, count in sorted(record.counts.items())]
    lines += ['', '## Parameters', '',
              'As used by each node' + ('' if record.parameters else
                                        ' (not stored in the bag: given or default values)')
              + ':', '', '```yaml', yaml.safe_dump(values, sort_keys=True).rstrip(), '```', '']
    write_text_atomically(out / 'report.md', '\n'.join(lines))
    return result

