"""The README's first command, timed: `experiment` (lock-step, report with animation) from
start to exit, split into its phases, with the package's Fast DDS profile and without it
(Fast DDS's defaults) in the same run.

Run: .venv/bin/python bench/everyday.py [--repeat N]
Target: the whole command <= the loop's wall time + 5 s (issue "fast everyday use").
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

from benchlib import BIN, core_speed, machine, without_domain_id

# a profiles file that sets nothing: Fast DDS's own defaults (5 initial announcements, 3 s
# writer heartbeats), as without the package's profile
EMPTY_PROFILES = ('<?xml version="1.0" encoding="UTF-8" ?>\n'
                  '<dds xmlns="http://www.eprosima.com"><profiles/></dds>\n')


def one_run(runs: Path, name: str, env: dict) -> dict:
    started = time.monotonic()
    proc = subprocess.run([str(BIN / 'experiment'), '--runs-dir', str(runs), '--name', name,
                           '--quiet'], capture_output=True, text=True, env=env)
    wall = time.monotonic() - started
    if proc.returncode != 0:
        raise RuntimeError(f'{name}: exit {proc.returncode}: {proc.stderr[-800:]}')
    facts = json.loads((runs / name / 'run.json').read_text())
    timing = json.loads((runs / name / 'metrics.json').read_text())['report_timing']
    report = timing['total_s']  # (figures and animation overlap)
    return {'wall': wall, 'loop': facts['wall_time_s'], 'report': report,
            'animation': timing.get('animation_s', 0.0),
            'rest': wall - facts['wall_time_s'] - report}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeat', type=int, default=3)
    args = parser.parse_args()
    print(machine())
    print(core_speed())
    with tempfile.TemporaryDirectory() as folder:
        runs = Path(folder)
        empty = runs / 'empty_profiles.xml'
        empty.write_text(EMPTY_PROFILES)
        setups = {'package profile': without_domain_id(),
                  "Fast DDS's defaults": dict(without_domain_id(),
                                               FASTRTPS_DEFAULT_PROFILES_FILE=str(empty))}
        results: dict[str, list[dict]] = {label: [] for label in setups}
        for i in range(args.repeat):  # interleaved, so both see the same machine
            for label, env in setups.items():
                results[label].append(one_run(runs, f'{i}-{len(results[label])}-'
                                              f'{label.split()[0].strip(chr(39))}', env))
    print(f"{'':22} {'wall s':>8} {'loop s':>8} {'report s':>9} {'(animation)':>12} "
          f"{'rest s':>8} {'wall - loop':>12}")
    for label, rows in results.items():
        median = {k: statistics.median(r[k] for r in rows) for k in rows[0]}
        print(f"{label:22} {median['wall']:8.2f} {median['loop']:8.2f} {median['report']:9.2f} "
              f"{median['animation']:12.2f} {median['rest']:8.2f} "
              f"{median['wall'] - median['loop']:12.2f}")
    print(f'(medians of {args.repeat}; rest: start-up, discovery, stop and flush; target: '
          'wall - loop <= 5 s)')
    print(core_speed())


if __name__ == '__main__':
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    main()
