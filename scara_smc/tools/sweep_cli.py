"""``sweep``: tracking error against chattering over a grid of gains, with the Pareto front.

ROS-free: every run of the grid is stepped together (scara_smc.sim.sweep), the arms'
dynamics compiled when numba is installed (--dynamics). The grid multiplies the configured
gains of any law (both axes alike) by the given factors; by default every gain but
force_limit is swept (chattering_free_smc: c, d and k), --gains names others. Factor 1
everywhere is the configured (for chattering_free_smc: the paper's) gain set.

Writes sweep.csv (one row per run) and pareto.png (RMS error against torque variation, the
non-dominated runs joined, the configured gains marked) into --output.

With --vary, a robustness study instead: every law of --laws with its configured gains
against plants drawn per run (robustness.csv, robustness.json with quantiles per law,
robustness.png). --workers N or --scheduler ADDRESS run the chunks on Dask (the results are
the same as here).
"""
from __future__ import annotations

import argparse
import csv
import itertools
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from scara_smc.core.laws import LawFailure
from scara_smc.params import build, definitions, errors, parameters
from scara_smc.params.arguments import add_parameter_arguments, at_least, name_list
from scara_smc.params.node_parameters import typed
from scara_smc.records.files import (
    WriteFailed,
    replaced_atomically,
    write_text_atomically,
    written_since,
)
from scara_smc.records.sweep_figures import write_figure, write_robustness_figure
from scara_smc.sim import compiled as compiled_plant
from scara_smc.sim.distributed import DEFAULT_CHUNK_RUNS
from scara_smc.sim.robustness import QUANTILES, draw, parse_variation, quantiles, study
from scara_smc.sim.sweep import VARIABLE_PLANT_PARAMETERS, pareto_front, sweep, sweep_runs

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


# the largest grid a sweep takes (runs): beyond it the result tables alone outgrow memory
# and a run takes hours here (about 300 runs/s)
MAX_RUNS = 1_000_000


def factors(text: str) -> np.ndarray:
    """'0.3:3:10' (10 log-spaced from 0.3 to 3) or '0.5,1,2': finite factors > 0."""
    try:
        if ':' in text:
            low, high, count = text.split(':')
            if not 1 <= int(count) <= MAX_RUNS:
                raise argparse.ArgumentTypeError(f"'{text}': 1 to {MAX_RUNS} factors")
            values = np.geomspace(float(low), float(high), int(count))
        else:
            values = np.array([float(x) for x in text.split(',')])
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}': LOW:HIGH:COUNT or a comma list of "
                                         'numbers') from None
    if not (np.isfinite(values).all() and (values > 0).all()):
        raise argparse.ArgumentTypeError(f"'{text}': every factor must be finite and > 0")
    return values


def _arguments(argv):
    parser = argparse.ArgumentParser(prog='sweep', description=__doc__.split('\n\n')[0])
    add_parameter_arguments(parser)
    parser.add_argument('--law', choices=list(build.LAWS), default='chattering_free_smc')
    parser.add_argument('--gains', help='comma list of the gains to sweep (default: all but '
                                         + ', '.join(UNSWEPT_BY_DEFAULT) + ')')
    parser.add_argument('--factors', default='0.3:3:10', type=factors,
                        help="factors of each swept gain: 'low:high:count' (log-spaced) or "
                             "a comma list (default 0.3:3:10; with three gains, 1000 runs)")
    study = parser.add_argument_group(
        'robustness', 'every law with its configured gains against many plants: '
                      'robustness.csv, robustness.png')
    study.add_argument('--vary', action='append', default=[], metavar='NAME=LOW:HIGH',
                       help='a plant-side parameter drawn per run (repeatable): '
                            + ', '.join(VARIABLE_PLANT_PARAMETERS))
    study.add_argument('--samples', type=at_least(1), default=200,
                       help='plants drawn at random (default 200)')
    study.add_argument('--grid', type=at_least(2), help='instead: this many points per parameter, '
                                                 'every combination')
    study.add_argument('--seed', type=int, default=0, help='of the random draws (default 0)')
    study.add_argument('--laws', type=name_list, default=list(build.LAWS),
                       help='comma list of laws (default: all)')
    cluster = parser.add_argument_group('on a Dask cluster (the distributed extra)')
    where = cluster.add_mutually_exclusive_group()
    where.add_argument('--workers', type=at_least(1), help='start a local cluster of N processes')
    where.add_argument('--scheduler', metavar='ADDRESS',
                       help='use a running scheduler, e.g. tcp://127.0.0.1:8786')
    cluster.add_argument('--chunk-runs', type=at_least(1), default=None,
                         help='runs per chunk on a cluster (default '
                              f'{DEFAULT_CHUNK_RUNS})')
    parser.add_argument('--dynamics', choices=('compiled', 'numpy'), default=None,
                        help="the arms' dynamics compiled by numba from the core's source, or "
                             'in numpy arrays (default: compiled when numba is installed)')
    parser.add_argument('-o', '--output', type=Path, default=Path('runs/sweep'))
    parser.add_argument('--no-progress', action='store_true')
    return parser.parse_args(argv)


def _compiled(dynamics: str | None) -> bool:
    """Whether the runs step compiled dynamics (--dynamics); ValueError when it asks for
    compiled dynamics and numba is not installed."""
    choice = None if dynamics is None else dynamics == 'compiled'
    return compiled_plant.resolve(choice, '--dynamics compiled')


def _prepare(args, client) -> str:
    """Compile (or load) the dynamics before the clock starts; what ran, for the summary. A
    cache numba cannot write (a full disk) leaves the runs on the numpy dynamics, saying so."""
    if not args.compiled:
        return 'numpy dynamics'
    if client is None:
        try:
            seconds = compiled_plant.warm_up()
        except OSError as error:
            print(f'sweep: the compiled dynamics cannot be cached ({error.strerror or error}): '
                  'the runs use the numpy dynamics', file=sys.stderr)
            args.compiled = False
            return 'numpy dynamics'
        if seconds > 2.0:
            print(f"sweep: compiled the arms' dynamics in {seconds:.1f} s (kept for the next "
                  'sweeps)', file=sys.stderr)
    return 'compiled dynamics'


def _client(args):
    """A Dask client for --workers or --scheduler, or None (in this process)."""
    if args.workers is None and args.scheduler is None:
        return None
    try:
        from scara_smc.sim import distributed
    except ImportError:
        raise ValueError('--workers/--scheduler need dask[distributed] (pip install '
                         '"scara_smc[distributed]")') from None
    if args.workers is not None:
        if args.workers < 1:
            raise ValueError(f'--workers {args.workers}: must be >= 1')
        return distributed.local_client(args.workers)
    try:
        return distributed.remote_client(args.scheduler)
    except (OSError, TimeoutError) as error:
        raise ValueError(f'--scheduler {args.scheduler}: {error}') from None


def _progress_bar(no_progress: bool, unit: str, desc: str):
    from tqdm import tqdm
    bar = tqdm(total=None, unit=unit, disable=no_progress, file=sys.stderr, desc=desc)

    def progress(done: int, total: int) -> None:
        bar.total = total
        bar.update(done - bar.n)
    return bar, progress


def main(argv: list[str] | None = None) -> int:
    args = _arguments(argv)
    overrides = {**dict(args.overrides), 'control_law': args.law}
    try:
        values = parameters.graph_values(args.params_file, overrides)
        if args.vary:
            variations = [parse_variation(text) for text in args.vary]
            laws = args.laws
            unknown = [law for law in laws if law not in build.LAWS]
            if unknown:
                raise ValueError(f"--laws: {', '.join(unknown)} unknown; laws: "
                                 + ', '.join(build.LAWS))
            problem = check_study(len(variations), len(laws), args.samples, args.grid)
            if problem:
                raise ValueError(problem)
        else:
            base = build.law_gains(values['controller'], args.law)
            names = swept_gains(base, args.gains)
            problem = check_grid(args.law, base, names, args.factors)
            if problem:
                raise ValueError(problem)
        if args.workers is not None and args.workers > len(os.sched_getaffinity(0)):
            raise ValueError(f'--workers {args.workers}: more than the '
                             f'{len(os.sched_getaffinity(0))} CPU(s) this process may use '
                             '(each local worker is a process that takes one)')
        args.compiled = _compiled(args.dynamics)
        args.output.mkdir(parents=True, exist_ok=True)  # before the runs, not after them
        client = _client(args)
    except OSError as error:
        print(f'sweep: cannot write {args.output}: {error.strerror or error}', file=sys.stderr)
        return 2
    except ValueError as error:
        print(f'sweep: {error}', file=sys.stderr)
        return 2
    started = time.time()
    try:
        if args.vary:
            return _robustness(args, values, variations, laws, client)
        return _gain_grid(args, values, base, names, client)
    except WriteFailed as error:  # the results first: what was written is kept
        kept = written_since(args.output, started)
        print(f'\nsweep: {error}; kept: {", ".join(kept) or "nothing"}', file=sys.stderr)
        return 1
    except LawFailure as error:  # (raised here or on a worker: the same one line)
        print(f'\nsweep: {error}', file=sys.stderr)
        return 1
    except Exception as error:  # noqa: BLE001 (only Dask's own: the others are bugs)
        if client is None or not type(error).__module__.startswith('distributed'):
            raise
        print(f'\nsweep: the Dask cluster lost the runs ({type(error).__name__}: '
              f'{str(error)[:200]}): nothing was written', file=sys.stderr)
        return 1
    finally:
        if client is not None:
            client.close()
            if args.workers is not None:
                client.cluster.close()


def _where(args, client) -> str:
    if client is None:
        return 'in this process'
    return (f'on {args.workers} local Dask worker(s)' if args.workers is not None
            else f'on the Dask scheduler {args.scheduler}')


def _runner(client, args):
    """(chunk_runs, run_chunks) for sweep_runs: on the cluster, or here in one chunk."""
    if client is None:
        return None, None
    from scara_smc.sim.distributed import chunk_runner
    return args.chunk_runs or DEFAULT_CHUNK_RUNS, chunk_runner(client)


def check_study(variations: int, laws: int, samples: int, grid: int | None) -> str | None:
    """What is wrong with a robustness study's size: more runs than MAX_RUNS."""
    plants = grid ** variations if grid else samples
    if plants * laws > MAX_RUNS:
        what = (f'--grid {grid} over {variations} parameter(s)' if grid
                else f'--samples {samples}')
        return (f'{what}: {plants:.3g} plants x {laws} law(s) make {plants * laws:.3g} runs, '
                f'more than {MAX_RUNS} (about {MAX_RUNS / 300 / 3600:.0f} h here)')
    return None


def check_grid(law: str, base, names, factors) -> str | None:
    """What is wrong with the grid of ``factors`` over ``names``: too many runs, or a gain
    its definition refuses (at the smallest or largest factor)."""
    runs = len(factors) ** len(names) + 1
    if runs > MAX_RUNS:
        return (f'--factors: {len(factors)} factors over {len(names)} gains make {runs:.3g} '
                f'runs, more than {MAX_RUNS} (about {MAX_RUNS / 300 / 3600:.0f} h here)')
    for name in names:
        definition = definitions.definitions()[f'{law}.{name}']
        for factor in (factors.min(), factors.max()):
            value = np.multiply(factor, getattr(base, name)).tolist()
            try:
                definition.check(value)
            except errors.ParameterError as error:
                return f'--factors {factor:g} x {law}.{name}: {error}'
    return None


def _gain_grid(args, values, base, names, client) -> int:
    grid = np.array(list(itertools.product(args.factors, repeat=len(names))))
    grid = np.vstack([np.ones(len(names)), grid])  # row 0: the configured gains
    gains = {name: np.multiply.outer(grid[:, i], np.array(getattr(base, name)))
             for i, name in enumerate(names)}
    chunk_runs, run_chunks = _runner(client, args)
    dynamics = _prepare(args, client)
    bar, progress = _progress_bar(args.no_progress, 'sample' if client is None else 'run',
                                  f'{len(grid)} runs')
    started = time.perf_counter()
    if client is None:
        result = sweep(values, args.law, gains, progress, compiled=args.compiled)
    else:
        result = sweep_runs(values, args.law, gains, chunk_runs=chunk_runs,
                            run_chunks=run_chunks, progress=progress, compiled=args.compiled)
    elapsed = time.perf_counter() - started
    bar.close()

    costs = np.column_stack([result.rms_error, result.torque_variation])
    finite = np.all(np.isfinite(costs), axis=1)
    front = np.zeros(len(grid), bool)
    front[finite] = pareto_front(costs[finite])
    with replaced_atomically(args.output / 'sweep.csv', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow([c for n in names for c in _columns(n, getattr(base, n))]
                        + ['rms_error_m', 'max_error_m', 'torque_variation_Nm_per_s', 'pareto'])
        for i in range(len(grid)):
            writer.writerow([v for n in names for v in np.atleast_1d(gains[n][i])]
                            + [result.rms_error[i], result.max_error[i],
                               result.torque_variation[i], int(front[i])])
    write_figure(args.output / 'pareto.png', costs, front, finite, args.law)
    duration = build.path(typed('trajectory', values['trajectory']).path).duration
    print(f'sweep: {len(grid)} runs of the {duration:g} s experiment in {elapsed:.1f} s '
          f'({len(grid) / elapsed:.0f} runs/s) {_where(args, client)}, {dynamics}')
    print(f'  configured gains: RMS error {result.rms_error[0] * 1e3:.3f} mm, torque variation '
          f'{result.torque_variation[0]:.0f} N m/s, '
          + ('on the Pareto front' if front[0] else 'dominated by '
             + str(int(np.sum(np.all(costs[finite] <= costs[0], axis=1)) - 1)) + ' runs'))
    print(f'  Pareto front: {int(front.sum())} runs; {int((~finite).sum())} runs diverged')
    print(f'  outputs: {args.output}/ (sweep.csv, pareto.png)')
    return 0


def _robustness(args, values, variations, laws, client) -> int:
    plants = draw(variations, args.samples, args.seed, args.grid)
    runs = len(next(iter(plants.values())))
    chunk_runs, run_chunks = _runner(client, args)
    dynamics = _prepare(args, client)
    bar, progress = _progress_bar(args.no_progress, 'run',
                                  f'{len(laws)} laws x {runs} plants')
    started = time.perf_counter()
    results = study(values, laws, plants, chunk_runs, run_chunks, progress, args.compiled)
    elapsed = time.perf_counter() - started
    bar.close()
    with replaced_atomically(args.output / 'robustness.csv', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(['law', 'plant'] + [v.name for v in variations]
                        + ['rms_error_m', 'max_error_m', 'torque_variation_Nm_per_s'])
        for law, result in results.items():
            for i in range(runs):
                writer.writerow([law, i] + [plants[v.name][i] for v in variations]
                                + [result.rms_error[i], result.max_error[i],
                                   result.torque_variation[i]])
    summary = quantiles(results)
    write_text_atomically(args.output / 'robustness.json', json.dumps(
        {'varied': {v.name: [v.low, v.high] for v in variations}, 'plants': runs,
         'seed': None if args.grid else args.seed, 'quantiles': list(QUANTILES),
         'laws': summary}, indent=2) + '\n')
    write_robustness_figure(args.output / 'robustness.png', results, variations)
    print(f'sweep: {len(laws)} laws x {runs} plants in {elapsed:.1f} s '
          f'({len(laws) * runs / elapsed:.0f} runs/s) {_where(args, client)}, {dynamics}; '
          'varied: '
          + ', '.join(f'{v.name} {v.low:g}..{v.high:g}' for v in variations))
    print(f"  {'law':<22} RMS error mm: median   p90    max    torque variation N m/s: median")
    for law, q in summary.items():
        rms = [x * 1e3 for x in q['rms_error']]
        print(f'  {law:<22} {rms[0]:17.3f} {rms[1]:6.3f} {rms[2]:6.3f} '
              f"{q['torque_variation'][0]:12.0f}")
    print(f'  outputs: {args.output}/ (robustness.csv, robustness.json, robustness.png)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
