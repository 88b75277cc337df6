"""The plant's threads while the recorder is stopped: CPU per thread every 0.5 s of a
real-time run, before, during and after a SIGSTOP of the experiment process (its recorder).

Each line: seconds since the first sample, phase, and every plant thread that used more than
5 % of a CPU in the last 0.5 s, by the scheduler's run time as the runaway watchdog reads it
("F": still real-time). With --dump, a `py-spy dump --native`
of the plant taken --dump-at seconds into the stop is written to the run folder (py-spy on
PATH, or --py-spy PATH). Then how the run ended.

Run: .venv/bin/python bench/recorder_stop.py [--stop 5] [--dump] [--set NAME=VALUE]
"""
from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import benchlib

from scara_smc.nodes.ros_env import without_domain_id
from scara_smc.rt.process_threads import ProcessThreads

SAMPLE_S = 0.5


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--stop', type=float, default=5.0, help='SIGSTOP length, s')
    parser.add_argument('--dump', action='store_true', help='py-spy dump of the plant')
    parser.add_argument('--dump-at', type=float, default=3.0, help='s into the stop')
    parser.add_argument('--py-spy', default=shutil.which('py-spy') or 'py-spy')
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE')
    args = parser.parse_args()
    runs = Path(tempfile.mkdtemp(prefix='bench_recorder_stop_'))
    print(f'machine: {benchlib.machine()}')
    print(benchlib.core_speed(), flush=True)
    extra = [word for value in args.set for word in ('--set', value)]
    proc = subprocess.Popen([str(benchlib.BIN / 'experiment'), '--runs-dir', str(runs),
                             '--name', 'stop', '--quiet', '--no-report', '--set',
                             'time_mode=real_time', '--set',
                             f'path.hold_duration={args.stop + 8.0}', '--timeout', '60',
                             *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=without_domain_id())
    try:
        time.sleep(5.0)  # start-up, then the loop runs for a while
        plant = benchlib.child_named(proc.pid, 'plant')
        if plant is None:
            raise SystemExit('no plant process found')
        threads = ProcessThreads(plant)  # the run time the runaway watchdog reads
        started = time.monotonic()
        previous = {t.tid: t.cpu_ns for t in threads.sample()}

        def sample(phase: str) -> None:
            nonlocal previous
            try:
                now = threads.sample()
            except OSError:
                print(f'{time.monotonic() - started:5.1f} {phase:8s} (the plant has exited)')
                return
            busy = [f'{threads.name(t.tid)}:{share:.2f}' + ('F' if t.real_time else '')
                    for t in sorted(now, key=lambda t: t.tid)
                    if (share := (t.cpu_ns - previous.get(t.tid, t.cpu_ns)) * 1e-9 / SAMPLE_S)
                    > 0.05]
            previous = {t.tid: t.cpu_ns for t in now}
            print(f'{time.monotonic() - started:5.1f} {phase:8s} ' + ' '.join(busy), flush=True)

        for _ in range(4):
            time.sleep(SAMPLE_S)
            sample('running')
        os.kill(proc.pid, signal.SIGSTOP)
        stopped = time.monotonic()
        dumped = not args.dump
        try:
            while time.monotonic() - stopped < args.stop:
                time.sleep(SAMPLE_S)
                sample('stopped')
                if not dumped and time.monotonic() - stopped >= args.dump_at:
                    dumped = True
                    out = subprocess.run([args.py_spy, 'dump', '--native', '--pid', str(plant)],
                                         capture_output=True, text=True, timeout=60)
                    (runs / 'plant-dump.txt').write_text(out.stdout + out.stderr)
                    print(f'py-spy dump: {runs / "plant-dump.txt"}')
        finally:
            os.kill(proc.pid, signal.SIGCONT)
        for _ in range(4):
            time.sleep(SAMPLE_S)
            sample('resumed')
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    own = [line for line in err.splitlines() if line.startswith('experiment:')]
    print(f'exit {proc.returncode}: ' + (own[-1] if own else '(no verdict line)'))
    print(benchlib.core_speed())


if __name__ == '__main__':
    main()
