"""How cost grows: with plant sub-steps, with recorded topics, with experiment length.

1. simulate() time against RK4 sub-steps per period (ROS-free);
2. recorder throughput against the number of topics (bench/recorder.py, short);
3. a long lock-step run of the composed graph with the recorder: wall time at each tenth of
   the run (should grow linearly) and resident memory of every process (should stay flat).

Run: .venv/bin/python bench/growth.py [--minutes 1]   (--minutes 10 for the 10-minute run)
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import benchlib

from scara_smc import parameters
from scara_smc.simulate import simulate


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

    def watch(pid: int) -> None:
        rss = {}
        for child in [pid] + benchlib.children_of(pid):
            try:
                rss['experiment' if child == pid else benchlib.process_name(child)] = \
                    benchlib.rss_mb(child)
            except (OSError, IndexError):
                pass
        samples.append((time.monotonic() - started, 0.0, rss))

    runs = Path(tempfile.mkdtemp(prefix='bench_growth_'))
    facts = benchlib.run_experiment(runs, 'long', '--no-report', '--composed', '--set',
                                    f'path.hold_duration={hold}', watch=watch)
    bag = sum(f.stat().st_size for f in (runs / 'long' / 'bag').iterdir())
    print(f"  {facts['samples']} samples ({minutes * 60:.0f} s simulated) in "
          f"{facts['wall_time_s']:.1f} s: {facts['real_time_factor']:.2f}x real time; "
          f'bag {bag / 1e6:.1f} MB')
    marks = [s for s in samples if s[2]]
    for fraction in (0.1, 0.5, 0.9):
        t, _, rss = marks[min(int(fraction * len(marks)), len(marks) - 1)]
        print(f'  at {t:6.1f} s wall: RSS ' + ', '.join(f'{k} {v:.0f} MB'
                                                      for k, v in sorted(rss.items())))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--minutes', type=float, default=1.0, help='length of the long run')
    args = parser.parse_args()
    print(f'machine: {benchlib.machine()}')
    print('1. plant sub-steps')
    substeps()
    print('2. recorded topics: see bench/recorder.py --topics 1,3,9')
    print(f'3. long lock-step run ({args.minutes:g} min simulated, composed, recorder on)')
    long_run(args.minutes)


if __name__ == '__main__':
    main()
