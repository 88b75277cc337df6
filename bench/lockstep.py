"""Lock-step experiment speed, recorder on, against the transport floor of the same run.

Runs the 2.5 s paper experiment with the built-in recorder as three processes and composed
in one process, and the ping-pong floor (bench/transport_floor.py) right before; prints the
real-time factor of each and its ratio to the matching floor: a lock-step period is one
round trip (state to the controller, command back), so samples per second over round trips
per second is the share of the floor the graph reaches.

Each is run in three configurations: every topic on every sample (the paper's bag); the
evaluation topics (true state, F, sigma, e) on every 10th sample only
(evaluation_period_samples.lock_step = 10, four publications fewer per period); and that with /clock
on every 10th sample too (clock_period_samples = 10).

Run: .venv/bin/python bench/lockstep.py [--repeat 1] [--thin 10] [--figure docs/lockstep.png]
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
    parser.add_argument('--figure', type=Path, help='also draw the figures as a bar chart (PNG)')
    args = parser.parse_args()
    print(f'machine: {benchlib.machine()}')
    print(benchlib.core_speed())
    floor = floors(3.0)
    runs = Path(tempfile.mkdtemp(prefix='bench_lockstep_'))
    period = 1e-3
    n = args.thin
    configurations = [('every topic on every sample', (1, 1)),
                      (f'evaluation topics on every {n}th sample', (n, 1)),
                      (f'evaluation topics and /clock on every {n}th sample', (n, n))]
    figures = {}
    for title, (every, clock_every) in configurations:
        best = {}
        for mode, extra in (('separate', ()), ('composed', ('--composed',))):
            for i in range(args.repeat):
                name = f'{mode}{every}_{clock_every}_{i}'
                facts = benchlib.run_experiment(
                    runs, name, '--no-report',
                    '--set', f'evaluation_period_samples.lock_step={every}',
                    '--set', f'clock_period_samples={clock_every}', *extra)
                if facts['real_time_factor'] > best.get(mode, 0.0):
                    best[mode] = facts['real_time_factor']
                    best[f'{mode}_bag'] = next((runs / name / 'bag').glob('*.mcap')).stat().st_size
        print(f'{title}:')
        for mode, key in (('separate', 'two_processes'), ('composed', 'one_process')):
            samples_per_s = best[mode] / period
            print(f'  {mode:9s}: {best[mode]:5.2f}x real time = {samples_per_s:6.0f} samples/s; '
                  f'floor {floor[key]:6.0f} round trips/s; ratio {samples_per_s / floor[key]:.2f}')
        figures[title] = (best['separate'], best['composed'])
        print(f"  bag: {best['separate_bag'] / 1e6:.2f} MB for 2.5 s of experiment "
              f"({best['separate_bag'] / 2.5 / 1e6:.2f} MB per second of experiment)")
    print(benchlib.core_speed())
    if args.figure:
        draw(args.figure, figures, floor, benchlib.machine())


def draw(path: Path, figures: dict[str, tuple[float, float]], floor: dict[str, float],
         machine: str) -> None:
    """Real-time factor per configuration, separate and composed, against the floors."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7.5, 4.2), dpi=110)
    width = 0.38
    for i, (separate, composed) in enumerate(figures.values()):
        for offset, value, color, label in ((-width / 2, separate, 'tab:blue', '3 processes'),
                                            (width / 2, composed, 'tab:orange', 'composed')):
            ax.bar(i + offset, value, width, color=color, label=label if i == 0 else None)
            ax.text(i + offset, value, f'{value:.2f}x', ha='center', va='bottom', fontsize=8)
    for key, style, label in (('two_processes', ':', '2-process ping-pong floor'),):
        ax.axhline(floor[key] * 1e-3, linestyle=style, color='gray', label=label)
    ax.set_xticks(range(len(figures)), [t.replace(' on every', '\non every')
                                        for t in figures], fontsize=8)
    ax.set_ylabel('real-time factor')
    ax.set_title('Lock-step 2.5 s experiment, recorder on: simulated s per wall s', fontsize=10)
    ax.legend(fontsize=8)
    ax.text(0.99, -0.3, machine, transform=ax.transAxes, ha='right', fontsize=7, color='gray')
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


if __name__ == '__main__':
    main()
