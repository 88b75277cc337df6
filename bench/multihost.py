"""The graph across two "hosts": network namespaces joined by a veth pair.

The plant runs in one namespace, experiment (trajectory, controller, recorder) in the other,
with ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET inside them only (their only link is the veth, so
nothing leaves the machine) and ``experiment --external plant``. For each one-way delay that
netem adds on both ends of the veth (0, 0.1, 0.5, 1 ms): the lock-step real-time factor and,
in real time, the share of samples whose command arrived before the next sample.

Needs root (ip netns, tc); says so and exits otherwise. Where the kernel has no netem
(``tc ... netem``: "Specified qdisc kind is unknown"), only the undelayed link is measured.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from core_speed import machine_speed  # noqa: E402 (this folder's)

from scara_smc.install import executable  # noqa: E402

BIN = executable('experiment').parent
NAMESPACES = ('scara_plant_host', 'scara_graph_host')
LINKS = ('veth_plant', 'veth_graph')
ADDRESSES = ('10.231.0.1/24', '10.231.0.2/24')
DELAYS_MS = (0.0, 0.1, 0.5, 1.0)
DOMAIN_ID = '42'


def sh(*command: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(command, capture_output=True, text=True, check=check)


def create() -> None:
    remove()
    for ns in NAMESPACES:
        sh('ip', 'netns', 'add', ns)
    sh('ip', 'link', 'add', LINKS[0], 'type', 'veth', 'peer', 'name', LINKS[1])
    for ns, link, address in zip(NAMESPACES, LINKS, ADDRESSES):
        sh('ip', 'link', 'set', link, 'netns', ns)
        sh('ip', '-n', ns, 'addr', 'add', address, 'dev', link)
        sh('ip', '-n', ns, 'link', 'set', link, 'up')
        sh('ip', '-n', ns, 'link', 'set', 'lo', 'up')
        sh('ip', '-n', ns, 'route', 'add', '224.0.0.0/4', 'dev', link)  # DDS discovery


def remove() -> None:
    for ns in NAMESPACES:
        sh('ip', 'netns', 'del', ns, check=False)


def set_delay(delay_ms: float) -> str | None:
    """netem delay on both ends of the veth; None, or why it cannot be set."""
    for ns, link in zip(NAMESPACES, LINKS):
        sh('ip', 'netns', 'exec', ns, 'tc', 'qdisc', 'del', 'dev', link, 'root', check=False)
        if delay_ms:
            done = sh('ip', 'netns', 'exec', ns, 'tc', 'qdisc', 'add', 'dev', link, 'root',
                      'netem', 'delay', f'{delay_ms}ms', check=False)
            if done.returncode:
                return done.stderr.strip()
    return None


def run(time_mode: str, folder: Path, name: str, extra: list[str]) -> dict:
    """One experiment across the two namespaces; its run.json."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET', ROS_DOMAIN_ID=DOMAIN_ID)
    env.pop('ROS_STATIC_PEERS', None)
    command = ['ip', 'netns', 'exec', NAMESPACES[1], str(BIN / 'experiment'), '--runs-dir',
               str(folder), '--name', name, '--external', 'plant', '--no-report', '--quiet',
               '--set', f'time_mode={time_mode}', *extra]
    experiment = subprocess.Popen(command, env=env, stderr=subprocess.PIPE, text=True)
    params = folder / name / 'parameters.yaml'
    deadline = time.monotonic() + 60
    while not params.is_file():
        if experiment.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(experiment.communicate()[1])
        time.sleep(0.1)
    plant = subprocess.Popen(['ip', 'netns', 'exec', NAMESPACES[0], str(BIN / 'plant'),
                              '--ros-args', '--params-file', str(params)], env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _, err = experiment.communicate(timeout=600)
    finally:
        plant.terminate()
        plant.wait(timeout=30)
    if experiment.returncode:
        raise RuntimeError(err.strip().splitlines()[-1] if err.strip() else 'failed')
    return json.loads((folder / name / 'run.json').read_text())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--hold', type=float, default=1.0,
                        help='path.hold_duration of each run, s (default 1: 3.5 s runs)')
    args = parser.parse_args()
    if os.geteuid() != 0 or not shutil.which('ip') or not shutil.which('tc'):
        print('multihost: needs root and the ip and tc commands (network namespaces, netem)',
              file=sys.stderr)
        return 1
    extra = ['--set', f'path.hold_duration={args.hold}']
    folder = Path(tempfile.mkdtemp(prefix='scara_multihost_'))
    create()
    try:
        print(machine_speed(), flush=True)
        print('one-way delay  lock-step real-time factor  real time: commands in time')
        for delay in DELAYS_MS:
            problem = set_delay(delay)
            if problem:
                print(f'{delay:9.1f} ms   not measured: netem: {problem}')
                continue
            lock = run('lock_step', folder, f'lock_{delay}', extra)
            real = run('real_time', folder, f'real_{delay}', extra)
            share = float(real['plant_loop'].get('in_time_share', 'nan'))
            print(f'{delay:9.1f} ms   {lock["real_time_factor"]:13.2f}x'
                  f'               {share:8.1%}')
    finally:
        remove()
        shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
