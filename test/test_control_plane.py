"""A run changes only when its orchestrator says so: a transition that experiment did not
request (another process deactivates the controller and answers the plant itself, or
deactivates the plant) fails the run at once, exit 1, naming the node and the transition."""
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from graph_support import BIN

from scara_smc.nodes.ros_env import without_domain_id

ENV = without_domain_id()
ROGUE = Path(__file__).parent / 'helpers' / 'rogue_manager.py'
# s from the foreign transition to the experiment's exit: what "at once" means here (it
# looks every poll; the rest is stopping the children and closing the bag)
STOPPED_WITHIN_S = 30.0


def _run_with_rogue(tmp_path: Path, target: str) -> tuple[int, str, str, float]:
    """An experiment (lock-step, a 20 s hold: far longer than the test) whose ``target`` a
    rogue deactivates once the run is under way; (exit code, its stderr, the rogue's
    output, s from the rogue's deactivation to the experiment's exit)."""
    proc = subprocess.Popen([str(BIN / 'experiment'), '--runs-dir', str(tmp_path), '--name',
                             'r', '--no-report', '--set', 'path.hold_duration=20.0'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    lines, domain = [], None
    for line in proc.stderr:
        lines.append(line)
        if found := re.search(r'ROS_DOMAIN_ID=(\d+)', line):
            domain = found[1]
        if line.startswith('experiment: started'):
            break
    assert domain is not None and proc.poll() is None, ''.join(lines)
    rogue = subprocess.Popen([sys.executable, str(ROGUE), target, 'lock_step'],
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                             env={**ENV, 'ROS_DOMAIN_ID': domain})
    try:
        said = rogue.stdout.readline()
        deactivated = time.monotonic()
        _, err = proc.communicate(timeout=120)
        took = time.monotonic() - deactivated
    finally:
        rogue.terminate()
        rogue.wait(timeout=30)
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, ''.join(lines) + err, said, took


@pytest.mark.parametrize('target', ['/controller', '/plant'])
def test_a_transition_the_run_did_not_request_fails_it_at_once_naming_it(tmp_path, target):
    code, err, said, took = _run_with_rogue(tmp_path, target)
    assert said.strip() == 'deactivated: True', said
    assert code == 1, err
    line = next((line for line in err.splitlines() if 'did not request' in line), '')
    assert f'{target}: deactivate (active -> deactivating)' in line, err
    assert 'rogue_manager' in line, line  # who holds a client of its ~/change_state
    assert took < STOPPED_WITHIN_S, err
    run = (tmp_path / 'r' / 'run.json').read_text()
    assert 'did not request' in run
