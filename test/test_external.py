"""experiment --external: a node started elsewhere (here: a separate process the test starts)
joins the run; one started with other values is refused, naming them."""
import json
import os
import re
import subprocess
from pathlib import Path

import pytest
from graph_support import BIN

from scara_smc.nodes.ros_env import without_domain_id


def _run_with_external_plant(tmp_path: Path, *plant_args: str, run_file: bool = True):
    proc = subprocess.Popen([str(BIN / 'experiment'), '--runs-dir', str(tmp_path), '--name',
                             'ext', '--external', 'plant', '--no-report',
                             '--external-timeout', '60'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=without_domain_id())  # it claims a free domain and says which
    first = proc.stderr.readline()
    domain = re.search(r'ROS_DOMAIN_ID=(\d+)', first)
    assert domain, first + proc.communicate()[1]
    params = tmp_path / 'ext' / 'parameters.yaml'
    assert params.is_file()  # written before the run starts
    files = ['--params-file', str(params)] if run_file else []
    plant = subprocess.Popen([str(BIN / 'plant'), '--ros-args', *files, *plant_args],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                             env=dict(os.environ, ROS_DOMAIN_ID=domain.group(1)))
    try:
        proc.wait(timeout=180)  # (communicate() would skip what readline() buffered)
        out, err = proc.stdout.read(), first + proc.stderr.read()
    finally:
        plant.terminate()
        try:
            plant.wait(timeout=20)
        except subprocess.TimeoutExpired:
            plant.kill()
    return proc.returncode, out, err


def test_an_external_plant_joins_the_run_and_the_bag_has_every_sample(tmp_path):
    code, out, err = _run_with_external_plant(tmp_path)
    assert code == 0, err
    assert 'waiting for the external plant' in err
    assert 'ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, ROS_DOMAIN_ID=' in err.splitlines()[0]
    facts = json.loads((tmp_path / 'ext' / 'run.json').read_text())
    assert set(facts['exit_codes']) == {'trajectory', 'controller'}  # the plant is not ours
    assert facts['recorded_counts']['joint_states'] == facts['samples'] == 2501
    assert facts['recorded_counts']['joint_commands'] == 2501


def test_an_external_plant_from_the_installed_configuration_is_set_up_for_the_run(tmp_path):
    """Started as `ros2 run scara_smc plant` would (autostart true, no required subscriber):
    its run control is not compared but set through its parameter service before this run's
    own nodes start, so it waits for the run's recorder and start, and the bag is whole."""
    code, out, err = _run_with_external_plant(tmp_path, run_file=False)
    assert code == 0, err
    assert "does not run with the run's parameters" not in err
    facts = json.loads((tmp_path / 'ext' / 'run.json').read_text())
    assert facts['recorded_counts']['joint_states'] == facts['samples'] == 2501
    assert facts['recorded_counts']['setpoint/pose'] == 2501
    assert facts['missing_messages'] == {}


@pytest.mark.parametrize('plant_args, named', [
    (('-p', 'arm.p1:=3.0'), 'arm.p1 = 3.0 where the run has 3.1877'),
    (('-p', 'payload_mass:=0.5'), 'payload_mass = 0.5 where the run has 0.0')])
def test_an_external_node_with_other_values_is_refused_naming_them(tmp_path, plant_args, named):
    code, _, err = _run_with_external_plant(tmp_path, *plant_args)
    assert code == 2, err
    assert named in err and "does not run with the run's parameters" in err


def test_external_names_a_node_of_the_graph(tmp_path):
    proc = subprocess.run([str(BIN / 'experiment'), '--runs-dir', str(tmp_path), '--external',
                           'planet'], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "'planet'" in proc.stderr and 'plant' in proc.stderr
