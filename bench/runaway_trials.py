"""Kill and stop trials of a real-time graph, with a normal-priority probe watching the machine.

Each trial runs ``experiment --set time_mode=real_time`` (three node processes, the built-in
recorder) and, once the loop runs, does one thing to it:
  kill-controller   SIGKILL the controller (the plant's reader of joint states and writer of
                    commands: the case that made Fast DDS writer threads spin)
  stop-recorder     SIGSTOP the experiment process (its recorder threads) for --stop seconds
  kill-trajectory   SIGKILL the trajectory
  none              nothing: the healthy run, for the probe's waits without a fault
A probe process at normal priority sleeps 5 ms at a time the whole trial and records how long
it was kept waiting beyond that (its p99, its max and when that wait began: the action comes
6 s after the trial's start); 5 s after the trial, every process left
with a real-time thread is listed (and killed). Also printed: how each run ended and what
the watchdogs reported.

Run: .venv/bin/python bench/runaway_trials.py [--trials 20] [--actions A ...] [--slow-host FACTOR]
     [--set N=V]
Targets: 0 real-time threads left, no probe wait above 100 ms, probe p99 <= 10 ms.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import benchlib
from slow_host import SlowHost

from scara_smc.nodes.ros_env import without_domain_id
from scara_smc.rt.process_threads import real_time_threads

ACTIONS = ('kill-controller', 'stop-recorder', 'kill-trajectory', 'none')
PROBE = textwrap.dedent('''
    import sys, time
    start = time.monotonic()
    end = start + float(sys.argv[1])
    waits = []
    while time.monotonic() < end:
        before = time.monotonic()
        time.sleep(0.005)
        waits.append((time.monotonic() - before - 0.005, before - start))
    worst = max(waits)
    waits.sort()
    print(waits[int(0.99 * (len(waits) - 1))][0], *worst)
''')


def real_time_processes() -> dict[int, str]:
    """pid -> command of every user process with a SCHED_FIFO/RR thread (kernel threads and
    this script's slow-host spinners left out)."""
    found = {}
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            command = (entry / 'cmdline').read_bytes().replace(b'\0', b' ').decode().strip()
            if command and int(entry.name) not in SPINNERS and real_time_threads(
                    int(entry.name)):
                found[int(entry.name)] = command[:80]
        except OSError:
            continue
    return found


SPINNERS: set[int] = set()


def trial(action: str, runs: Path, index: int, stop_s: float, extra: list[str]) -> dict:
    name = f'{index:02d}-{action}'
    proc = subprocess.Popen([str(benchlib.BIN / 'experiment'), '--runs-dir', str(runs),
                             '--name', name, '--quiet', '--no-report', '--set',
                             'time_mode=real_time', '--set', 'path.hold_duration=6.0',
                             '--timeout', '30', *extra], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=without_domain_id())
    time.sleep(6.0)  # start-up, then the loop runs for a while
    target = (None if action == 'none' else proc.pid if action == 'stop-recorder'
              else benchlib.child_named(proc.pid, action.split('-')[1]))
    if target is not None:
        if action == 'stop-recorder':
            os.kill(target, signal.SIGSTOP)
            time.sleep(stop_s)
            os.kill(target, signal.SIGCONT)
        else:
            os.kill(target, signal.SIGKILL)
    try:
        _, err = proc.communicate(timeout=90)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    time.sleep(5.0)
    left = real_time_processes()
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    reports = [json.loads(p.read_text()) for p in (runs / name).glob('runaway-*.json')]
    own = [line for line in err.splitlines() if line.startswith('experiment:')]
    last = (own or [''])[-1]
    return {'name': name, 'exit': proc.returncode, 'left': left, 'last_line': last[:160],
            'hit': target is not None or action == 'none',
            'runaway': [f"{r['process']} {r['rt_cpus']:.2f} CPUs" for r in reports]}


def probed(function, seconds: float):
    """Run ``function`` with a probe over ``seconds``; (its result, probe p99 s, max s, when
    the longest wait began, s after the trial's start)."""
    probe = subprocess.Popen([sys.executable, '-c', PROBE, str(seconds)],
                             stdout=subprocess.PIPE, text=True)
    result = function()
    p99, worst, when = (float(x) for x in probe.communicate(timeout=seconds + 60)[0].split())
    return result, p99, worst, when


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--trials', type=int, default=(len(ACTIONS) - 1) * 2)
    parser.add_argument('--stop', type=float, default=5.0, help='SIGSTOP length, s')
    parser.add_argument('--actions', nargs='+', choices=ACTIONS, default=list(ACTIONS[:-1]),
                        help='what the trials do, in turn')
    parser.add_argument('--slow-host', type=float, default=1.0, metavar='FACTOR')
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                        help='a parameter of every trial (experiment --set)')
    args = parser.parse_args()
    extra = [word for value in args.set for word in ('--set', value)]
    runs = Path(tempfile.mkdtemp(prefix='bench_runaway_'))
    print(f'machine: {benchlib.machine()}'
          + (f'; slow-host emulation x{args.slow_host:g}' if args.slow_host > 1 else '')
          + ''.join(f'; --set {value}' for value in args.set))
    with SlowHost(args.slow_host) as host:
        SPINNERS.update(host.pids)
        print(benchlib.core_speed(), flush=True)
        left_total = 0
        for index in range(args.trials):
            action = args.actions[index % len(args.actions)]
            r, p99, worst, when = probed(
                lambda a=action, i=index: trial(a, runs, i, args.stop, extra), 28.0)
            left_total += len(r['left'])
            missed = '' if r['hit'] else '(no target) '
            print(f"{r['name']:22s} {missed}exit {r['exit']}  probe p99 {p99 * 1e3:6.1f} ms max "
                  f"{worst * 1e3:6.1f} ms at {when:4.1f} s  real-time left {len(r['left'])}  "
                  f"runaway {r['runaway'] or '-'}  | {r['last_line']}", flush=True)
        print(f'{args.trials} trials: {left_total} processes left with a real-time thread')
        print(benchlib.core_speed())


if __name__ == '__main__':
    main()
