"""Lock-step experiment speed, recorder on, against the transport floor of the same run.

Runs the 2.5 s paper experiment with the built-in recorder as three processes and composed
in one process, and the ping-pong floor (bench/transport_floor.py) right before; prints the
real-time factor of each and its ratio to the matching floor: a lock-step period is one
round trip (state to the controller, command back), so samples per second over round trips
per second is the share of the floor the graph reaches.

Each is run in three configurations: every topic on every sample (the paper's bag); the
evaluation topics (true state, F, sigma, e) on every 10th sample only
(evaluation_period_samples = 10, four publications fewer per period); and that with /clock
on every 10th sample too (clock_period_samples = 10).

Run: .venv/bin/python bench/lockstep.py [--repeat 1] [--thin 10]
Targets: separate processes >= 0.8 x the 2-process floor; composed >= 10 x real time.
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import benchlib
from transport_floor import floors


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeat', type=int, default=1, help='runs of each (best kept)')
    parser.add_argument('--thin', type=int, default=10,
                        help='evaluation_period_samples and clock_period_samples when thinned')
    args = parser.parse_args()
    print(f'machine: {benchlib.machine()}')
    floor = floors(3.0)
    runs = Path(tempfile.mkdtemp(prefix='bench_lockstep_'))
    period = 1e-3
    n = args.thin
    configurations = [('every topic on every sample', (1, 1)),
                      (f'evaluation topics on every {n}th sample', (n, 1)),
                      (f'evaluation topics and /clock on every {n}th sample', (n, n))]
    for title, (every, clock_every) in configurations:
        best = {}
        for mode, extra in (('separate', ()), ('composed', ('--composed',))):
            for i in range(args.repeat):
                name = f'{mode}{every}_{clock_every}_{i}'
                facts = benchlib.run_experiment(
                    runs, name, '--no-report', '--set', f'evaluation_period_samples={every}',
                    '--set', f'clock_period_samples={clock_every}', *extra)
                if facts['real_time_factor'] > best.get(mode, 0.0):
                    best[mode] = facts['real_time_factor']
                    best[f'{mode}_bag'] = next((runs / name / 'bag').glob('*.mcap')).stat().st_size
        print(f'{title}:')
        for mode, key in (('separate', 'two_processes'), ('composed', 'one_process')):
            samples_per_s = best[mode] / period
            print(f'  {mode:9s}: {best[mode]:5.2f}x real time = {samples_per_s:6.0f} samples/s; '
                  f'floor {floor[key]:6.0f} round trips/s; ratio {samples_per_s / floor[key]:.2f}')
        print(f"  bag: {best['separate_bag'] / 1e6:.2f} MB for 2.5 s of experiment "
              f"({best['separate_bag'] / 2.5 / 1e6:.2f} MB per second of experiment)")


if __name__ == '__main__':
    main()
