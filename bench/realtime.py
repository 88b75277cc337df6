"""Real time at 1 kHz, every topic recorded, against the machine's own floor, in one run.

For each load (idle, then one busy process per core at normal priority) it runs:
  floor        bench/rt_floor.py: two rclpy processes, one JointState each way per period,
               SCHED_FIFO, memory locked, one CPU each, idle CPUs polling (the best
               settings the OS allows, and the graph's real-time defaults)
  3 processes  the experiment as plant, trajectory and controller processes, with the
               default real-time scheduling (fifo, cpus auto, memory locked, idle polling)
               and with scheduling.policy other (the kernel's default, and none of the
               rest), the built-in recorder in the experiment
  composed     the same in one process, both schedulings
each for --seconds of wall time, and prints per run: commands that reached the plant
before the next sample (in_time_share), state-to-command latency p50/p99/p99.9/max, the
spread of the interval between samples, missed periods, safe-torque-off events, messages
the bag misses, CPU per process, and the ratio of the share in time to the floor's under
the same load.

Run: .venv/bin/python bench/realtime.py [--seconds 30] [--only NAME ...] [--loads idle busy]
Targets: 3 processes >= 99.5 %, p99 <= 500 us, period std <= 50 us, no safe torque off;
composed >= 99.9 %; under load >= 99 %; >= 0.995 of the floor.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import benchlib
import rt_floor
from slow_host import SlowHost

CONFIGURATIONS = {
    '3 processes, fifo': [],
    '3 processes, other': ['--set', 'scheduling.policy=other'],
    'composed, fifo': ['--composed'],
    'composed, other': ['--composed', '--set', 'scheduling.policy=other'],
}


def busy_processes(seconds: float) -> list[subprocess.Popen]:
    """One CPU-bound process per core at normal priority, each ending by itself."""
    loop = f'import time\nend = time.monotonic() + {seconds}\nwhile time.monotonic() < end: pass'
    return [subprocess.Popen([sys.executable, '-c', loop]) for _ in range(os.cpu_count() or 1)]


def graph_run(name: str, extra: list[str], seconds: float, runs: Path) -> dict:
    cpu: dict[str, float] = {}

    def watch(pid: int) -> None:
        cpu.update(benchlib.per_process(pid, 'experiment (recorder)', benchlib.cpu_seconds))

    facts = benchlib.run_experiment(runs, name.replace(' ', '_').replace(',', ''),
                                    '--no-report', '--set', 'time_mode=real_time',
                                    '--set', f'path.hold_duration={seconds - 2.0}', *extra,
                                    watch=watch)
    loop = facts['plant_loop']
    wall = facts['wall_time_s']
    nodes = ('plant', 'controller', 'trajectory')
    return {'in_time_share': float(loop['in_time_share']),
            'cpu_per_period': {n: float(facts[f'{n}_loop'].get('cpu_per_period_p50_us', 'nan'))
                               for n in nodes},
            'cpu_per_period_p99': {
                n: float(facts[f'{n}_loop'].get('cpu_per_period_p99_us', 'nan')) for n in nodes},
            'loop_failures': facts.get('loop_failures', []),
            'p50': float(loop['latency_p50_us']), 'p99': float(loop['latency_p99_us']),
            'p999': float(loop['latency_p999_us']), 'max': float(loop['latency_max_us']),
            'period_std': float(loop['period_std_us']), 'period_max': float(loop['period_max_us']),
            'missed': int(loop['missed_periods']), 'torque_off': int(loop['torque_off_events']),
            'missing': sum(facts['missing_messages'].values()),
            'cpu': {n: s / wall for n, s in sorted(cpu.items())}}


def floor_run(seconds: float) -> dict:
    f = rt_floor.main(['--seconds', str(seconds), '--lock-memory', '--pin', '--idle-poll'])
    return {'in_time_share': f['in_time_share'], 'p50': f['rtt_p50_us'], 'p99': f['rtt_p99_us'],
            'p999': f['rtt_p999_us'], 'max': f['rtt_max_us'], 'period_std': float('nan'),
            'period_max': float('nan'), 'missed': f['missed_periods'], 'torque_off': 0,
            'missing': 0, 'cpu': {'pacer': f['pacer_cpu_share']},
            'cpu_per_period': {'pacer': f['pacer_cpu_share'] * 1e3}, 'cpu_per_period_p99': {},
            'loop_failures': []}


def show(name: str, r: dict, floor: dict | None) -> None:
    ratio = f"{r['in_time_share'] / floor['in_time_share']:.3f}" if floor else '-'
    cpu = ', '.join(f'{n} {c:.0%}' for n, c in r['cpu'].items())
    print(f"  {name:20s} in time {r['in_time_share']:8.3%}  ratio {ratio:>5}  latency p50 "
          f"{r['p50']:4.0f} p99 {r['p99']:5.0f} p99.9 {r['p999']:5.0f} max {r['max']:6.0f} us  "
          f"period std {r['period_std']:5.0f} max {r['period_max']:6.0f} us  missed "
          f"{r['missed']}  torque off {r['torque_off']}  bag misses {r['missing']}  CPU: {cpu}",
          flush=True)
    per_period = ', '.join(
        f'{n} {v:.0f}' + (f"/{r['cpu_per_period_p99'][n]:.0f}" if n in r['cpu_per_period_p99']
                          else '') for n, v in r['cpu_per_period'].items())
    known = [v for v in r['cpu_per_period'].values() if v == v]
    # composed: every node reports the one process's CPU
    total = max(known, default=0) if name.startswith('composed') else sum(known)
    print(f"  {'':20s} CPU per period (p50/p99 us): {per_period}; whole graph {total:.0f} us"
          + ('  LOOP FAILED: ' + '; '.join(r['loop_failures']) if r['loop_failures'] else ''),
          flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=30.0)
    parser.add_argument('--only', nargs='*', default=None,
                        help='configurations to run (floor is always run): '
                             + ', '.join(repr(c) for c in CONFIGURATIONS))
    parser.add_argument('--loads', nargs='*', default=['idle', 'busy'],
                        choices=['idle', 'busy'])
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                        help='a parameter for every graph run, as experiment --set (repeatable)')
    parser.add_argument('--slow-host', type=float, default=1.0, metavar='FACTOR',
                        help='emulate a host FACTOR times slower (bench/slow_host.py)')
    args = parser.parse_args()
    with SlowHost(args.slow_host):
        run_all(args)


def run_all(args) -> None:
    runs = Path(tempfile.mkdtemp(prefix='bench_realtime_'))
    print(f'machine: {benchlib.machine()}; {args.seconds:g} s per run, every topic recorded'
          + (f'; slow-host emulation x{args.slow_host:g}' if args.slow_host > 1 else ''))
    print(benchlib.core_speed(), flush=True)
    settings = [arg for value in args.set for arg in ('--set', value)]
    if args.set:
        print('every graph run with ' + ', '.join(args.set))
    chosen = {n: c + settings for n, c in CONFIGURATIONS.items()
              if args.only is None or n in args.only}
    for load in args.loads:
        print(f'{load}:' if load == 'idle' else f'{load} (one busy process per core, normal '
              'priority):', flush=True)
        busy = busy_processes(args.seconds * (len(chosen) + 1) + 120) if load == 'busy' else []
        try:
            floor = floor_run(args.seconds)
            show('floor (2 processes)', floor, None)
            for name, extra in chosen.items():
                try:
                    show(name, graph_run(f'{load} {name}', extra, args.seconds, runs), floor)
                except RuntimeError as error:  # the run stopped (a runaway, a dead node)
                    print(f'  {name:20s} RUN STOPPED: {str(error).strip().splitlines()[-1]}',
                          flush=True)
            print('  ' + benchlib.core_speed(), flush=True)
        finally:
            for proc in busy:
                proc.kill()
                proc.wait()


if __name__ == '__main__':
    main()
