"""Real-time mode at 1 kHz while recording: deadlines, latency, jitter, CPU per node.

Runs the experiment with time_mode real_time for --seconds of wall time (the path's hold is
stretched), as three processes with the built-in recorder, and prints the plant's loop
statistics: the share of periods whose command (answering sample k) reached the plant before
sample k+1, state-to-command latency p50/p99/max, the period's mean, spread and maximum, and
the CPU time each process used per second.

Run: .venv/bin/python bench/realtime.py [--seconds 10] [--composed] [--evaluation-every N]
Targets: in time >= 99.5 %, latency p99 <= 500 us.
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import benchlib


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=10.0)
    parser.add_argument('--composed', action='store_true')
    parser.add_argument('--evaluation-every', type=int, default=1,
                        help='evaluation_period_samples (1: every topic on every sample)')
    args = parser.parse_args()
    print(f'machine: {benchlib.machine()}; evaluation topics on every '
          f'{args.evaluation_every} sample(s)' + ('; composed' if args.composed else ''))
    hold = args.seconds - 2.0
    cpu: dict[str, float] = {}

    def watch(pid: int) -> None:
        cpu.update(benchlib.per_process(pid, 'experiment (recorder)', benchlib.cpu_seconds))

    runs = Path(tempfile.mkdtemp(prefix='bench_realtime_'))
    facts = benchlib.run_experiment(runs, 'rt', '--no-report', '--set', 'time_mode=real_time',
                                    '--set', f'path.hold_duration={hold}',
                                    '--set', f'evaluation_period_samples={args.evaluation_every}',
                                    *(['--composed'] if args.composed else []), watch=watch)
    loop = facts['plant_loop']
    wall = facts['wall_time_s']
    print(f"{facts['samples']} samples in {wall:.2f} s of wall time")
    print(f"command before the next sample: {float(loop['in_time_share']):.2%} "
          f"({loop['answered_in_time']} in time, {loop['late_commands']} late)   target >= 99.5 %")
    print(f"state -> command latency: p50 {float(loop['latency_p50_us']):.0f} us, "
          f"p99 {float(loop['latency_p99_us']):.0f} us, max {float(loop['latency_max_us']):.0f} us"
          '   target p99 <= 500 us')
    print(f"period: mean {float(loop['period_mean_us']):.0f} us, std "
          f"{float(loop['period_std_us']):.0f} us, max {float(loop['period_max_us']):.0f} us; "
          f"late periods (> 1.5 T): {loop['late_periods']}")
    print('safe torque off (no command for command_timeout_periods): '
          f"{loop.get('torque_off_events', 0)} time(s), "
          f"{loop.get('torque_off_periods', 0)} periods")
    if facts.get('missing_messages'):
        print(f"messages the bag misses: {facts['missing_messages']}")
    for name, seconds in sorted(cpu.items()):
        print(f'CPU {name:22s} {seconds / wall:5.0%} of a core')


if __name__ == '__main__':
    main()
