"""Shared pieces of the benchmarks: the environment, running experiments, reading /proc."""
from __future__ import annotations

import json
import os
import platform
import signal
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from scara_smc.install import executable  # noqa: E402
from scara_smc.nodes.ros_env import use_localhost_ros, without_domain_id  # noqa: E402

BIN = executable('experiment').parent
use_localhost_ros(os.environ)
# started as a background job (SIGINT ignored), the benchmarks would hand the ignore on to
# every process they start, which would then miss a SIGINT sent before its entry point's
# handler: children of a process with a handler start with the default disposition
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


def machine() -> str:
    return (f'{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, '
            f'load {os.getloadavg()[0]:.2f}')


def children_of(pid: int) -> list[int]:
    found = []
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            try:
                for line in (entry / 'status').read_text().splitlines():
                    if line.startswith('PPid:') and int(line.split()[1]) == pid:
                        found.append(int(entry.name))
            except OSError:
                pass
    return found


def child_named(parent: int, name: str) -> int | None:
    """The child of ``parent`` running the executable ``name`` (python .../bin/NAME ...)."""
    for pid in children_of(parent):
        try:
            words = Path(f'/proc/{pid}/cmdline').read_bytes().decode(errors='replace').split('\0')
        except OSError:
            continue
        if any(Path(word).name == name for word in words[:2]):
            return pid
    return None


def process_name(pid: int) -> str:
    argv = (Path('/proc') / str(pid) / 'cmdline').read_bytes().decode().split('\0')
    script = argv[1] if Path(argv[0]).name.startswith('python') and len(argv) > 1 else argv[0]
    return Path(script).name


def per_process(pid: int, root_name: str, measure) -> dict[str, float]:
    """``measure(p)`` for process ``pid`` (named ``root_name``) and each of its children, by
    name; processes that exit meanwhile are left out."""
    values = {}
    for child in [pid] + children_of(pid):
        try:
            name = root_name if child == pid else process_name(child)
            if name:  # a child that has exited has no command line any more
                values[name] = measure(child)
        except (OSError, IndexError):
            pass
    return values


def cpu_seconds(pid: int) -> float:
    fields = (Path('/proc') / str(pid) / 'stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def rss_mb(pid: int) -> float:
    for line in (Path('/proc') / str(pid) / 'status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024
    return 0.0


def run_experiment(runs: Path, name: str, *args: str, watch=None) -> dict:
    """Run ``experiment`` to completion; return its run.json (wall time, real-time factor...).

    ``watch(pid)`` is called every 0.2 s while it runs (to sample /proc)."""
    env = without_domain_id()
    proc = subprocess.Popen([str(BIN / 'experiment'), '--runs-dir', str(runs), '--name', name,
                             '--quiet', *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)
    while proc.poll() is None:
        if watch is not None:
            watch(proc.pid)
        time.sleep(0.2)
    out, err = proc.communicate()
    facts_file = runs / name / 'run.json'
    facts = json.loads(facts_file.read_text()) if facts_file.is_file() else {}
    if proc.returncode != 0 and 'plant_loop' not in facts:  # not a run whose loop failed
        raise RuntimeError(f'experiment {name} failed: {err}')
    return facts


def core_speed() -> str:
    """This machine's speed now, as bench/core_speed.py measures it: printed beside every
    figure."""
    from core_speed import machine_speed
    return machine_speed()

