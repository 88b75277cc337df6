"""``sweep``: tracking error against chattering over a grid of gains, with the Pareto front.

ROS-free: every run of the grid is stepped together in numpy arrays (scara_smc.sweep). The
grid multiplies the configured gains of any law (both axes alike) by the given factors; by
default every gain but force_limit is swept (chattering_free_smc: c, d and k), --gains names
others. Factor 1 everywhere is the configured (for chattering_free_smc: the paper's) gain set.

Writes sweep.csv (one row per run) and pareto.png (RMS error against torque variation, the
non-dominated runs joined, the configured gains marked) into --output.
"""
from __future__ import annotations

import argparse
import csv
import itertools
import sys
import time
from pathlib import Path

import numpy as np

from scara_smc import build, parameters
from scara_smc.sweep import pareto_front, sweep
from scara_smc.tools.cli import add_parameter_arguments

# not swept unless asked for: the bound of the force, not a gain of the law's dynamics
UNSWEPT_BY_DEFAULT = ('force_limit',)


def swept_gains(base, requested: str | None) -> tuple[str, ...]:
    """The gains of ``base`` to sweep: the comma list ``requested`` or every gain but
    UNSWEPT_BY_DEFAULT; ValueError naming an unknown one."""
    known = [f for f in base.__dataclass_fields__]
    if not requested:
        return tuple(name for name in known if name not in UNSWEPT_BY_DEFAULT)
    names = tuple(name.strip() for name in requested.split(','))
    unknown = [name for name in names if name not in known]
    if unknown:
        raise ValueError(f"--gains: {', '.join(unknown)} not a gain of this law; its gains: "
                         + ', '.join(known))
    return names


def _columns(name: str, value) -> list[str]:
    return [f'{name}_{axis}' for axis in 'xy'] if np.ndim(value) else [name]


def factors(text: str) -> np.ndarray:
    """'0.3:3:10' (10 log-spaced from 0.3 to 3) or '0.5,1,2'."""
    if ':' in text:
        low, high, count = text.split(':')
        return np.geomspace(float(low), float(high), int(count))
    return np.array([float(x) for x in text.split(',')])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='sweep', description=__doc__.split('\n\n')[0])
    add_parameter_arguments(parser)
    parser.add_argument('--law', choices=list(build.LAWS), default='chattering_free_smc')
    parser.add_argument('--gains', help='comma list of the gains to sweep (default: all but '
                                         + ', '.join(UNSWEPT_BY_DEFAULT) + ')')
    parser.add_argument('--factors', default='0.3:3:10', type=factors,
                        help="factors of each swept gain: 'low:high:count' (log-spaced) or "
                             "a comma list (default 0.3:3:10; with three gains, 1000 runs)")
    parser.add_argument('-o', '--output', type=Path, default=Path('runs/sweep'))
    parser.add_argument('--no-progress', action='store_true')
    args = parser.parse_args(argv)
    overrides = {**dict(args.overrides), 'control_law': args.law}
    try:
        values = parameters.graph_values(args.params_file, overrides)
        base = build.law_gains(values['controller'], args.law)
        names = swept_gains(base, args.gains)
    except ValueError as error:
        print(f'sweep: {error}', file=sys.stderr)
        return 2
    try:  # before the runs, not after them
        args.output.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        print(f'sweep: cannot write {args.output}: {error.strerror or error}', file=sys.stderr)
        return 2
    grid = np.array(list(itertools.product(args.factors, repeat=len(names))))
    grid = np.vstack([np.ones(len(names)), grid])  # row 0: the configured gains
    gains = {name: np.multiply.outer(grid[:, i], np.array(getattr(base, name)))
             for i, name in enumerate(names)}

    from tqdm import tqdm
    bar = tqdm(total=None, unit='sample', disable=args.no_progress, file=sys.stderr,
               desc=f'{len(grid)} runs')

    def progress(done: int, total: int) -> None:
        bar.total = total
        bar.update(done - bar.n)

    started = time.perf_counter()
    result = sweep(values, args.law, gains, progress)
    elapsed = time.perf_counter() - started
    bar.close()

    costs = np.column_stack([result.rms_error, result.torque_variation])
    finite = np.all(np.isfinite(costs), axis=1)
    front = np.zeros(len(grid), bool)
    front[finite] = pareto_front(costs[finite])
    args.output.mkdir(parents=True, exist_ok=True)
    with open(args.output / 'sweep.csv', 'w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow([c for n in names for c in _columns(n, getattr(base, n))]
                        + ['rms_error_m', 'max_error_m', 'torque_variation_Nm_per_s', 'pareto'])
        for i in range(len(grid)):
            writer.writerow([v for n in names for v in np.atleast_1d(gains[n][i])]
                            + [result.rms_error[i], result.max_error[i],
                               result.torque_variation[i], int(front[i])])
    write_figure(args.output / 'pareto.png', costs, front, finite, args.law)
    duration = build.path(values['trajectory']).duration
    print(f'sweep: {len(grid)} runs of the {duration:g} s experiment in {elapsed:.1f} s '
          f'({len(grid) / elapsed:.0f} runs/s)')
    print(f'  configured gains: RMS error {result.rms_error[0] * 1e3:.3f} mm, torque variation '
          f'{result.torque_variation[0]:.0f} N m/s, '
          + ('on the Pareto front' if front[0] else 'dominated by '
             + str(int(np.sum(np.all(costs[finite] <= costs[0], axis=1)) - 1)) + ' runs'))
    print(f'  Pareto front: {int(front.sum())} runs; {int((~finite).sum())} runs diverged')
    print(f'  outputs: {args.output}/ (sweep.csv, pareto.png)')
    return 0


def write_figure(path: Path, costs, front, finite, law: str) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.6), dpi=110)
    ok = costs[finite]
    ax.scatter(ok[:, 1], ok[:, 0] * 1e3, s=6, alpha=0.4, label='grid')
    order = np.argsort(costs[front][:, 1])
    ax.plot(costs[front][order, 1], costs[front][order, 0] * 1e3, 'o-', color='C3',
            markersize=3, label='Pareto front')
    ax.plot(costs[0, 1], costs[0, 0] * 1e3, '*', color='k', markersize=12,
            label='configured gains' + (' (paper)' if law == 'chattering_free_smc' else ''))
    ax.set_xscale('log')
    ax.set_yscale('log')
    ax.set_xlabel('torque total variation, both joints [N m/s]  (chattering)')
    ax.set_ylabel('RMS tracking error [mm]')
    ax.set_title(f'{law}: tracking against chattering')
    ax.grid(True, which='both', alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


if __name__ == '__main__':
    raise SystemExit(main())
