"""Lock-step experiment speed, recorder on, against the transport floor of the same run.

Runs the 2.5 s paper experiment with the built-in recorder as three processes and composed
in one process, and the ping-pong floor (bench/transport_floor.py) right before; prints the
real-time factor of each and its ratio to the matching floor: a lock-step period is one
round trip (state to the controller, command back), so samples per second over round trips
per second is the share of the floor the graph reaches.

Run: .venv/bin/python bench/lockstep.py [--repeat 2]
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
    parser.add_argument('--repeat', type=int, default=2, help='runs of each (best kept)')
    args = parser.parse_args()
    print(f'machine: {benchlib.machine()}')
    floor = floors(3.0)
    runs = Path(tempfile.mkdtemp(prefix='bench_lockstep_'))
    best = {}
    for mode, extra in (('separate', ()), ('composed', ('--composed',))):
        for i in range(args.repeat):
            facts = benchlib.run_experiment(runs, f'{mode}{i}', '--no-report', *extra)
            best[mode] = max(best.get(mode, 0.0), facts['real_time_factor'])
        bag = next((runs / f'{mode}0' / 'bag').glob('*.mcap'))
        best[f'{mode}_bag'] = bag.stat().st_size
    period = 1e-3
    for mode, key in (('separate', 'two_processes'), ('composed', 'one_process')):
        samples_per_s = best[mode] / period
        print(f'{mode:9s}: {best[mode]:5.2f}x real time = {samples_per_s:6.0f} samples/s; '
              f'floor {floor[key]:6.0f} round trips/s; ratio {samples_per_s / floor[key]:.2f}')
    print(f"bag: {best['separate_bag'] / 1e6:.2f} MB for 2.5 s of experiment "
          f"({best['separate_bag'] / 2.5 / 1e6:.2f} MB per second of experiment)")


if __name__ == '__main__':
    main()
