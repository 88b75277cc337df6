"""Start, then stop at a random instant: how long each process takes to exit after SIGINT.

Each trial starts either `experiment` (lock-step or real time, alternately) or the three node
executables side by side as a user would in three terminals (through `ros2 run` when ros2cli
is on PATH, and --ros2-run is given), waits a random time from the exec of each program
(--max-delay: from the interpreter's start to well into the run), sends SIGINT to the process
group of each, as Ctrl-C does, and measures the time to exit. A process still running after
--bound s is a hang: its threads' stacks are written to its log (the nodes' stack signal;
with gdb on PATH, every native thread's too, into NAME-PID.gdb.txt: a process already past
its Python shutdown writes nothing on the signal), kept in the trial's folder, and it is
killed.

Prints one line per hang, then per kind: trials, hangs, the largest and the median exit time,
and the exit codes seen.

Run: .venv/bin/python bench/start_stop.py [--trials 100] [--kinds experiment,nodes]
Target: 0 hangs in 100 trials of each kind; every exit within 5 s.
"""
from __future__ import annotations

import argparse
import collections
import os
import random
import shutil
import signal
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import benchlib

from scara_smc.names import STACKS_SIGNAL
from scara_smc.nodes.ros_env import without_domain_id

NODES = ('plant', 'trajectory', 'controller')
STACKS_WAIT_S = 1.0


def _command(executable: str, ros2_run: bool) -> list[str]:
    if ros2_run:
        return ['ros2', 'run', 'scara_smc', executable]
    return [str(benchlib.BIN / executable)]


def _start(kind: str, trial: int, folder: Path, ros2_run: bool
           ) -> dict[str, tuple[subprocess.Popen, Path]]:
    """The trial's processes by name, each with its log."""
    time_mode = ('lock_step', 'real_time')[trial % 2]
    env = without_domain_id()
    started = {}
    if kind == 'experiment':
        log = folder / 'experiment.log'
        started['experiment'] = (subprocess.Popen(
            [*_command('experiment', ros2_run), '--runs-dir', str(folder), '--name', 'run',
             '--no-report', '--quiet', '--set', f'time_mode={time_mode}',
             '--set', 'path.hold_duration=5.0'],
            stdout=log.open('w'), stderr=subprocess.STDOUT, env=env, process_group=0), log)
        return started
    env['ROS_DOMAIN_ID'] = str(150 + trial % 50)
    for name in NODES:
        log = folder / f'{name}.log'
        started[name] = (subprocess.Popen(
            [*_command(name, ros2_run), '--ros-args', '-p', f'time_mode:={time_mode}',
             '-p', "required_subscriber:=''", '-p', 'path.hold_duration:=5.0'],
            stdout=log.open('w'), stderr=subprocess.STDOUT, env=env, process_group=0), log)
    return started


def _descendants(pid: int) -> list[int]:
    found, frontier = [], [pid]
    while frontier:
        children = benchlib.children_of(frontier.pop())
        found += children
        frontier += children
    return found


def _native_stacks(pid: int, folder: Path, name: str) -> None:
    """Every thread's native stack of ``pid`` into the trial's folder, if gdb is here."""
    gdb = shutil.which('gdb')
    if gdb is None:
        return
    with (folder / f'{name}-{pid}.gdb.txt').open('w') as out:
        subprocess.run([gdb, '-p', str(pid), '-batch', '-ex', 'thread apply all bt'],
                       stdout=out, stderr=subprocess.STDOUT, timeout=120, check=False)


def _stop(processes: dict[str, tuple[subprocess.Popen, Path]], bound: float
          ) -> dict[str, tuple[float, int | None]]:
    """SIGINT to each process's group (each was started in a group of its own), as a
    terminal's Ctrl-C reaches its whole foreground group at once: a child that `ros2 run` has
    just forked gets it with its parent, which only waits for the child and never passes the
    signal on; (s to exit, exit code or None for a hang) by name."""
    sent = time.monotonic()
    for proc, _ in processes.values():
        try:
            os.killpg(proc.pid, signal.SIGINT)
        except ProcessLookupError:
            pass
    result = {}
    for name, (proc, _) in processes.items():
        try:
            code: int | None = proc.wait(timeout=max(0.0, bound - (time.monotonic() - sent)))
        except subprocess.TimeoutExpired:
            code = None
        result[name] = (time.monotonic() - sent, code)
    for name, (_, code) in result.items():
        if code is None:  # a hang: its stacks (and its children's) into the log, then kill
            pids = [processes[name][0].pid, *_descendants(processes[name][0].pid)]
            for pid in pids:
                _native_stacks(pid, processes[name][1].parent, name)
            for pid in pids:
                try:
                    os.kill(pid, STACKS_SIGNAL)
                except ProcessLookupError:
                    pass
            time.sleep(STACKS_WAIT_S)
            for pid in pids:
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            processes[name][0].wait()
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--trials', type=int, default=100, help='per kind')
    parser.add_argument('--kinds', default='experiment,nodes')
    parser.add_argument('--max-delay', type=float, default=4.0, help='s, from the start')
    parser.add_argument('--bound', type=float, default=5.0, help='s to exit, else a hang')
    parser.add_argument('--ros2-run', action='store_true',
                        help='start through `ros2 run` (ros2cli on PATH)')
    parser.add_argument('--seed', type=int, default=1)
    args = parser.parse_args()
    if args.ros2_run and not shutil.which('ros2'):
        raise SystemExit('start_stop: --ros2-run: no ros2 on PATH')
    random.seed(args.seed)
    root = Path(tempfile.mkdtemp(prefix='bench_start_stop_'))
    print(f'machine: {benchlib.machine()}')
    print(benchlib.core_speed(), flush=True)
    kinds = args.kinds.split(',')
    times: dict[str, list[float]] = collections.defaultdict(list)
    codes: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    hangs: dict[str, int] = collections.Counter()
    for trial in range(args.trials):
        for kind in kinds:
            folder = root / f'{kind}-{trial:03d}'
            folder.mkdir()
            processes = _start(kind, trial, folder, args.ros2_run)
            delay = random.uniform(0.0, args.max_delay)
            time.sleep(delay)
            stopped = _stop(processes, args.bound)
            for name, (took, code) in stopped.items():
                times[kind].append(took)
                codes[kind][code] += 1
                if code is None:
                    hangs[kind] += 1
                    print(f'hang: {kind} trial {trial} ({("lock_step", "real_time")[trial % 2]}'
                          f', SIGINT {delay:.2f} s after the start): {name} still running '
                          f'after {args.bound:g} s; stacks in {processes[name][1]}', flush=True)
            odd = {name: code for name, (_, code) in stopped.items()
                   if code is not None and code not in (0, 130)}
            if odd:
                print(f'exit codes {odd}: {kind} trial {trial}, SIGINT {delay:.2f} s after the '
                      f'start; logs in {folder}', flush=True)
            if all(code is not None for _, code in stopped.values()) and not odd:
                shutil.rmtree(folder, ignore_errors=True)
        if (trial + 1) % 10 == 0:
            print(f'{trial + 1} trials: hangs ' + ', '.join(f'{k} {hangs[k]}' for k in kinds),
                  flush=True)
    print(f"{'kind':12s} {'trials':>6s} {'hangs':>5s} {'max s':>6s} {'median s':>8s}  exit codes")
    for kind in kinds:
        print(f'{kind:12s} {args.trials:6d} {hangs[kind]:5d} {max(times[kind]):6.2f} '
              f'{statistics.median(times[kind]):8.2f}  {dict(codes[kind])}')
    print(f'logs of the hangs: {root}')


if __name__ == '__main__':
    main()
