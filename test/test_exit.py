"""A process's ROS side ends before its interpreter does (scara_smc.nodes.teardown): when a
tool's main returns, its DDS participant is deleted, so that Fast DDS's static destructor
has none left to delete at exit (where a participant of the graph leaving at the same
moment can hang the exit)."""
import signal
import subprocess
import sys
import time

import pytest

from scara_smc.experiment.graph_calls import wait_until
from scara_smc.nodes.ros_env import without_domain_id

# Runs an executable's entry point, then prints the Fast DDS receive threads still running
# (one per locator of a live participant) once its main has returned.
PROBE = '''
import os, sys
from scara_smc import entry
program = sys.argv.pop(1)
code = entry.run(program, entry.TARGETS[program])
names = [open(f'/proc/self/task/{t}/comm').read().strip() for t in os.listdir('/proc/self/task')]
print('receive threads after main:', sorted(n for n in names if n.startswith('dds.udp')),
      flush=True)
sys.exit(code)
'''
AFTER_MAIN = 'receive threads after main: '


def _probe(tmp_path, program: str, *args: str, env=None) -> tuple[subprocess.Popen, object]:
    log = tmp_path / f'{program}.log'
    stream = open(log, 'w')
    proc = subprocess.Popen([sys.executable, '-c', PROBE, program, *args], stdout=stream,
                            stderr=subprocess.STDOUT, start_new_session=True, cwd=tmp_path,
                            env=env)
    return proc, log


def _finish(proc: subprocess.Popen, log) -> tuple[int, str]:
    try:
        code = proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail(f'no exit within 60 s:\n{log.read_text()}')
    return code, log.read_text()


@pytest.mark.parametrize('node', ['plant', 'trajectory', 'controller'])
def test_a_node_stopped_by_sigint_has_no_dds_participant_left_when_its_main_returns(
        tmp_path, node):
    proc, log = _probe(tmp_path, node)
    # configured (and spinning): its publishers, subscriptions and lifecycle services exist
    wait_until(lambda: 'configure (from unconfigured)' in log.read_text()
               or proc.poll() is not None, 60, lambda: log.read_text())
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    code, text = _finish(proc, log)
    assert code == 0, text
    assert f'{AFTER_MAIN}[]' in text, text


def test_an_experiment_has_no_dds_participant_left_when_its_main_returns(tmp_path):
    proc, log = _probe(tmp_path, 'experiment', '--no-report', '--no-animation', '--quiet',
                       '--launcher', 'executables', '--set', 'path.hold_duration=0.2',
                       env=without_domain_id())  # (it claims a domain of its own)
    code, text = _finish(proc, log)
    assert code == 0, text
    assert f'{AFTER_MAIN}[]' in text, text


STUCK = '''
import time
import rclpy
from scara_smc.nodes.teardown import release_ros


class StuckNode:
    """Stands for a node whose destruction never returns (Fast DDS spinning on a lock)."""

    def destroy_node(self):
        time.sleep(600)


rclpy.init()
release_ros([StuckNode()])
print('released', flush=True)
'''


def test_an_end_of_the_ros_side_that_never_returns_still_ends_the_process(tmp_path):
    proc = subprocess.run([sys.executable, '-c', STUCK], capture_output=True, text=True,
                          timeout=120, cwd=tmp_path)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert 'released' not in proc.stdout
    # every thread's stack, the stuck one's naming where it was
    assert 'in destroy_node' in proc.stderr and 'in release_ros' in proc.stderr, proc.stderr
