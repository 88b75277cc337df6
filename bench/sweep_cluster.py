"""Sweep runs per second: in this process against 1 and 2 local Dask workers, in one run;
with --scaling, runs per second in this process against the number of runs, with the arms'
dynamics compiled and in numpy arrays (numpy only up to --numpy-up-to runs: it is slow).

The same 4000 gain sets of the paper's law (update_gain times 0.5..2); the cluster splits
them into chunks of --chunk-runs and steps each chunk in numpy arrays on a worker. Cluster
start-up is timed apart from the sweep. On 2 shared cores, 2 workers can at best halve the
time of the in-process sweep.
"""
from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from scara_smc.params import parameters
from scara_smc.sim.distributed import chunk_runner, local_client
from scara_smc.sim.sweep import sweep, sweep_runs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=4000)
    parser.add_argument('--chunk-runs', type=int, default=2000)
    parser.add_argument('--scaling', metavar='N,N,...', nargs='?',
                        const='100,1000,10000,100000',
                        help='runs/s in this process for each number of runs (default '
                             '100,1000,10000,100000), then exit')
    parser.add_argument('--numpy-up-to', type=int, default=10000,
                        help='--scaling: the largest sweep also run with numpy dynamics')
    args = parser.parse_args()
    values = parameters.graph_values()
    if args.scaling:
        scaling(values, [int(n) for n in args.scaling.split(',')], args.numpy_up_to)
        return
    base = np.array(values['controller']['chattering_free_smc.update_gain'])
    gains = {'update_gain': np.linspace(0.5, 2.0, args.runs)[:, None] * base}
    print(f'machine: {platform.processor() or platform.machine()}, {args.runs} runs of the '
          f'2.5 s experiment, chunks of {args.chunk_runs}')
    started = time.perf_counter()
    reference = sweep(values, 'chattering_free_smc', gains)
    here = time.perf_counter() - started
    print(f'in this process:   {here:6.1f} s = {args.runs / here:6.1f} runs/s')
    for workers in (1, 2):
        started = time.perf_counter()
        client = local_client(workers)
        startup = time.perf_counter() - started
        try:
            started = time.perf_counter()
            result = sweep_runs(values, 'chattering_free_smc', gains, chunk_runs=args.chunk_runs,
                                run_chunks=chunk_runner(client))
            elapsed = time.perf_counter() - started
        finally:
            client.close()
            client.cluster.close()
        same = np.array_equal(result.rms_error, reference.rms_error)
        print(f'{workers} Dask worker(s):  {elapsed:6.1f} s = {args.runs / elapsed:6.1f} runs/s '
              f'({here / elapsed:.2f}x in-process; cluster start {startup:.1f} s; results '
              f"{'identical' if same else 'DIFFER'})")


def scaling(values, counts: list[int], numpy_up_to: int) -> None:
    """Runs per second of one in-process sweep of each size: the per-sample Python is paid
    once per sweep, the array work once per run."""
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from benchlib import core_speed

    from scara_smc.sim import compiled
    print(core_speed())
    print(f'compiled dynamics ready in {compiled.warm_up():.1f} s (compiled or loaded)')
    base = np.array(values['controller']['chattering_free_smc.update_gain'])
    print('   runs  dynamics       s      runs/s')
    for runs in counts:
        gains = {'update_gain': np.linspace(0.5, 2.0, runs)[:, None] * base}
        for fast in (True, False):
            if not fast and runs > numpy_up_to:
                continue
            started = time.perf_counter()
            sweep(values, 'chattering_free_smc', gains, compiled=fast)
            elapsed = time.perf_counter() - started
            print(f"{runs:7d}  {'compiled' if fast else 'numpy':9s} {elapsed:7.1f} "
                  f'{runs / elapsed:10.0f}', flush=True)
    print(core_speed())

if __name__ == '__main__':
    main()
