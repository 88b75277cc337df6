"""How cost grows: with plant sub-steps, with recorded topics, with experiment length.

1. simulate() time against RK4 sub-steps per period (ROS-free);
2. recorder throughput against the number of topics (bench/recorder.py, short);
3. a long lock-step run of the composed graph with the recorder: the bag's size and growth
   rate at tenths of the run (a constant rate: time linear in length) and the resident
   memory of every process (should stay flat).

Run: .venv/bin/python bench/growth.py [--minutes 1]   (--minutes 10 for the 10-minute run)
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import benchlib

from scara_smc.params import parameters
from scara_smc.sim.simulate import simulate


def substeps() -> None:
    for n in (1, 2, 4, 8, 16):
        values = parameters.graph_values(overrides={'integration_substeps': n})
        best = float('inf')
        for _ in range(3):
            started = time.perf_counter()
            simulate(values)
            best = min(best, time.perf_counter() - started)
        print(f'  {n:2d} sub-steps: simulate 2.5 s in {best:.3f} s ({2.5 / best:5.1f}x real time)')


def long_run(minutes: float) -> None:
    hold = minutes * 60 - 2.0
    samples: list[tuple[float, float, dict]] = []
    started = time.monotonic()
    runs = Path(tempfile.mkdtemp(prefix='bench_growth_'))
    bag_dir = runs / 'long' / 'bag'

    def watch(pid: int) -> None:
        bag_bytes = sum(f.stat().st_size for f in bag_dir.glob('*.mcap'))
        samples.append((time.monotonic() - started, bag_bytes,
                        benchlib.per_process(pid, 'experiment', benchlib.rss_mb)))

    facts = benchlib.run_experiment(runs, 'long', '--no-report', '--composed', '--set',
                                    f'path.hold_duration={hold}', watch=watch)
    bag = sum(f.stat().st_size for f in bag_dir.iterdir())
    print(f"  {facts['samples']} samples ({minutes * 60:.0f} s simulated) in "
          f"{facts['wall_time_s']:.1f} s: {facts['real_time_factor']:.2f}x real time; "
          f'bag {bag / 1e6:.1f} MB')
    # the bag grows by the same bytes per sample: its growth rate is the loop's rate
    marks = [s for s in samples if s[2]]
    previous = marks[0]
    for fraction in (0.1, 0.3, 0.5, 0.7, 0.9, 1.0):
        mark = marks[min(int(fraction * len(marks)), len(marks) - 1)]
        t, size, rss = mark
        rate = (size - previous[1]) / max(t - previous[0], 1e-9) / 1e6
        previous = mark
        print(f'  at {t:6.1f} s wall: bag {size / 1e6:6.1f} MB (+{rate:4.2f} MB/s); RSS '
              + ', '.join(f'{k} {v:.0f} MB' for k, v in sorted(rss.items())))

def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--minutes', type=float, default=1.0, help='length of the long run')
    args = parser.parse_args()
    print(f'machine: {benchlib.machine()}')
    print(benchlib.core_speed(), flush=True)
    print('1. plant sub-steps')
    substeps()
    print('2. recorded topics: see bench/recorder.py --topics 1,3,9')
    print(f'3. long lock-step run ({args.minutes:g} min simulated, composed, recorder on)')
    long_run(args.minutes)


if __name__ == '__main__':
    main()
