"""``compare``: every control law against every scenario, as a table and overlay figures.

Each case is a full run: by default the node graph in lock-step (``experiment --composed``,
its bag read back), with --simulate the ROS-free simulator (the reference the graph
reproduces; the table says which). Scenarios are parameter overrides from
config/scenarios.yaml (plant-side: the controller is not told).

Writes into --output (default runs/compare/): comparison.md, comparison.csv, and per scenario
overlay_<scenario>.png (error norm and elbow torque of every law).
"""
from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from scara_smc.core.laws import LawFailure
from scara_smc.install import executable
from scara_smc.nodes.ros_env import without_domain_id
from scara_smc.params import build, errors, parameters
from scara_smc.params.arguments import add_parameter_arguments, name_list
from scara_smc.records.files import (
    WriteFailed,
    pyplot,
    replaced_atomically,
    save_figure_atomically,
    write_text_atomically,
    written_since,
)

SCENARIO_FILE = 'scenarios.yaml'


@dataclass
class Case:
    """One law in one scenario: time (s), error norm (m), commanded torques (N m), metrics."""

    law: str
    scenario: str
    t: np.ndarray
    error_norm: np.ndarray
    torque: np.ndarray
    metrics: dict[str, Any]


def scenarios() -> dict[str, dict[str, Any]]:
    """The scenarios of config/scenarios.yaml, by name."""
    return parameters.package_yaml(SCENARIO_FILE)


def simulate_case(law: str, scenario: str, overrides: dict[str, Any], files) -> Case:
    from scara_smc.sim.simulate import experiment_metrics, simulate
    result = simulate(parameters.graph_values(files, {**overrides, 'control_law': law}))
    return Case(law, scenario, result.t, np.hypot(*result.error.T), result.torque,
                experiment_metrics(result).as_dict())


class CaseFailed(Exception):
    """A case whose run failed: one line, its tool's last words."""


def graph_case(law: str, scenario: str, overrides: dict[str, Any], files, runs: Path) -> Case:
    from scara_smc.records.bag_analysis import (
        read_record,
        record_metrics,
        record_parameters,
        tip_positions,
    )
    name = f'{law}-{scenario}'
    command = [str(executable('experiment')), '--composed', '--no-report',
               '--quiet', '--runs-dir', str(runs), '--name', name]
    for path in files:
        command += ['--params-file', str(path)]
    for key, value in {**overrides, 'control_law': law}.items():
        command += ['--set', f'{key}={yaml.safe_dump(value, default_flow_style=True).strip()}']
    done = subprocess.run(command, capture_output=True, text=True, env=without_domain_id())
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ['no output'])[-1]
        raise CaseFailed(f'experiment exited {done.returncode} ({runs / name}): {last}')
    record = read_record(runs / name / 'bag')
    values = record_parameters(record)
    error = record.x_desired - tip_positions(record, values)
    return Case(law, scenario, record.t, np.hypot(*error.T), record.torque,
                record_metrics(record, values).as_dict())


COLUMNS = [
    ('law', lambda c: c.law), ('scenario', lambda c: c.scenario),
    ('rms_error_mm', lambda c: 1e3 * c.metrics['tracking_error_m']['rms']),
    ('max_error_mm', lambda c: 1e3 * c.metrics['tracking_error_m']['max']),
    ('peak_tau1_Nm', lambda c: c.metrics['peak_abs_torque_Nm'][0]),
    ('peak_tau2_Nm', lambda c: c.metrics['peak_abs_torque_Nm'][1]),
    ('tv_tau1_Nm_per_s', lambda c: c.metrics['torque_total_variation_Nm_per_s'][0]),
    ('tv_tau2_Nm_per_s', lambda c: c.metrics['torque_total_variation_Nm_per_s'][1]),
    ('hf_share_tau2', lambda c: c.metrics['torque_power_share_above_cutoff'][1]),
    ('saturated_share', lambda c: c.metrics['torque_saturation_share']),
]


def write_table(cases: list[Case], out: Path, label: str) -> None:
    rows = [[f(c) for _, f in COLUMNS] for c in cases]
    with replaced_atomically(out / 'comparison.csv', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow([name for name, _ in COLUMNS])
        writer.writerows(rows)
    lines = [f'# Controller comparison ({label})', '',
             'RMS/max: Cartesian error of the true tip. tv: torque total variation per second. '
             'hf: share of elbow-torque power above 50 Hz. saturated: share of samples with a '
             'torque at its limit.', '',
             '| law | scenario | RMS mm | max mm | peak tau1 N m | peak tau2 N m | '
             'tv tau1 N m/s | tv tau2 N m/s | hf tau2 | saturated |',
             '|---|---|---|---|---|---|---|---|---|---|']
    for row in rows:
        lines.append('| {} | {} | {:.3f} | {:.3f} | {:.1f} | {:.1f} | {:.0f} | {:.0f} | '
                     '{:.0%} | {:.1%} |'.format(*row))
    write_text_atomically(out / 'comparison.md', '\n'.join(lines) + '\n')


def write_overlays(cases: list[Case], out: Path) -> list[Path]:
    plt = pyplot()
    written = []
    for scenario in dict.fromkeys(c.scenario for c in cases):
        fig, (top, bottom) = plt.subplots(2, 1, figsize=(7.0, 6.0), dpi=110, sharex=True)
        for case in (c for c in cases if c.scenario == scenario):
            top.plot(case.t, case.error_norm * 1e3, label=case.law, linewidth=0.9)
            bottom.plot(case.t, case.torque[:, 1], label=case.law, linewidth=0.6)
        top.set_ylabel('|e| [mm]')
        top.set_title(f'scenario {scenario}: tracking error and elbow torque')
        top.legend(fontsize=8)
        bottom.set_ylabel('elbow torque [N m]')
        bottom.set_xlabel('time [s]')
        for ax in (top, bottom):
            ax.grid(True, alpha=0.3)
        fig.tight_layout()
        path = out / f'overlay_{scenario}.png'
        save_figure_atomically(fig, path)
        plt.close(fig)
        written.append(path)
    return written


def main(argv: list[str] | None = None) -> int:
    all_scenarios = scenarios()
    parser = argparse.ArgumentParser(prog='compare', description=__doc__.split('\n\n')[0])
    add_parameter_arguments(parser)
    parser.add_argument('--laws', type=name_list, default=list(build.LAWS),
                        help='comma-separated control laws (default: all)')
    parser.add_argument('--scenarios', type=name_list, default=list(all_scenarios),
                        help='comma-separated scenarios of config/scenarios.yaml (default: all)')
    parser.add_argument('--simulate', action='store_true',
                        help='use the ROS-free simulator instead of the node graph')
    parser.add_argument('-o', '--output', type=Path, default=Path('runs/compare'))
    args = parser.parse_args(argv)
    laws, chosen = args.laws, args.scenarios
    unknown = [law for law in laws if law not in build.LAWS] + [
        s for s in chosen if s not in all_scenarios]
    if unknown:
        print(f'compare: unknown law or scenario: {", ".join(unknown)}; laws: '
              f'{", ".join(build.LAWS)}; scenarios: {", ".join(all_scenarios)}', file=sys.stderr)
        return 2
    base = dict(args.overrides)
    try:
        for scenario in chosen:  # every combination is checked before anything runs
            parameters.graph_values(args.params_file, {**base, **(all_scenarios[scenario] or {})})
    except errors.ParameterError as error:
        print(f'compare: {error}', file=sys.stderr)
        return 2
    try:
        args.output.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        print(f'compare: cannot write {args.output}: {error.strerror or error}', file=sys.stderr)
        return 2
    cases: list = []
    failed: list[str] = []
    started = time.time()
    total = len(laws) * len(chosen)
    for i, (scenario, law) in enumerate((s, law) for s in chosen for law in laws):
        overrides = {**base, **(all_scenarios[scenario] or {})}
        print(f'[{i + 1}/{total}] {law} / {scenario}', file=sys.stderr, flush=True)
        try:
            if args.simulate:
                cases.append(simulate_case(law, scenario, overrides, args.params_file))
            else:
                cases.append(graph_case(law, scenario, overrides, args.params_file,
                                        args.output / 'runs'))
        except (LawFailure, CaseFailed) as error:  # the other cases still run, are written
            failed.append(f'{law} / {scenario}: {error}')
            print(f'compare: {failed[-1]}', file=sys.stderr)
    if not cases:
        return 1
    label = ('ROS-free simulator, --simulate' if args.simulate
             else 'node graph, lock-step, composed')
    try:
        write_table(cases, args.output, label)  # the table first, then the figures
        write_overlays(cases, args.output)
    except WriteFailed as error:
        kept = written_since(args.output, started)
        print(f'compare: {error}; kept: {", ".join(kept) or "nothing"}', file=sys.stderr)
        return 1
    print((args.output / 'comparison.md').read_text())
    print(f'compare: {args.output}/ (comparison.md, comparison.csv, overlay_*.png)')
    if failed:
        print(f'compare: {len(failed)} of {total} case(s) failed: ' + '; '.join(failed),
              file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
