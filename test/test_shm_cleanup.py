"""Fast DDS shared-memory segments of dead participants are removed, those of live ones kept."""
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

from scara_smc.nodes import ros_env

# helper programs, each a process of its own
HELPERS = Path(__file__).resolve().parent / 'helpers'



def _start_owner():
    proc = subprocess.Popen([sys.executable, str(HELPERS / 'segment_owner.py')],
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == 'ready'
    # its own segments: those whose _el lock it holds (it maps other participants' too, to
    # read from and write to them)
    time.sleep(0.5)  # the participant is up, its segments locked
    locked = {line.split()[5].rsplit(':', 1)[-1]
              for line in Path('/proc/locks').read_text().splitlines()
              if len(line.split()) > 5 and line.split()[4] == str(proc.pid)}
    maps = Path(f'/proc/{proc.pid}/maps').read_text()
    segments = set()
    for name in re.findall(r'/dev/shm/(fastrtps_\w+)', maps):
        lock = ros_env.SHM_FOLDER / (name + '_el')
        try:
            if str(lock.stat().st_ino) in locked:
                segments.add(name)
        except OSError:
            pass
    return proc, segments


def test_a_killed_participants_segments_go_and_a_live_ones_stay(monkeypatch):
    if not ros_env.SHM_FOLDER.is_dir():
        return
    monkeypatch.setattr(ros_env, 'BROKEN_SEGMENT_AGE', 0.0)  # no need to wait 10 s here
    killed, dead_segments = _start_owner()
    alive, live_segments = _start_owner()
    try:
        assert dead_segments and live_segments
        os.kill(killed.pid, signal.SIGKILL)
        killed.wait(timeout=10)
        time.sleep(0.1)
        removed = set(ros_env.remove_stale_shm_segments())
        # its own segments; a port segment another participant still writes to stays
        own = {name for name in dead_segments if '_port' not in name}
        assert own and own <= removed
        assert not any((ros_env.SHM_FOLDER / name).exists() for name in own)
        live_own = live_segments
        assert live_own and not live_own & removed
        assert all((ros_env.SHM_FOLDER / name).exists() for name in live_own)
    finally:
        for proc in (killed, alive):
            if proc.poll() is None:
                proc.kill()
            proc.wait(timeout=10)
