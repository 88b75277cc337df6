"""A peer on the experiment's domain: another writer on the graph's inputs is found, the
nodes go safe and the experiment fails naming it; domains are not shared."""
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from graph_support import BIN

from scara_smc.nodes.ros_env import without_domain_id

ENV = without_domain_id()

# helper programs, each a process of its own
HELPERS = Path(__file__).resolve().parent / 'helpers'





def run_with_a_peer(tmp_path, time_mode: str, peer: list[str]):
    """Run ``experiment`` (a 20 s hold) and, once it is under way, start the helper program
    ``peer`` on its domain; (exit code, its lines, its stderr)."""
    proc = subprocess.Popen([str(BIN / 'experiment'), '--runs-dir', str(tmp_path), '--name',
                             'r', '--no-report', '--set', f'time_mode={time_mode}', '--set',
                             'path.hold_duration=20.0'], stderr=subprocess.PIPE, text=True,
                            env=ENV)
    other = None
    try:
        first = proc.stderr.readline()
        domain = re.search(r'ROS_DOMAIN_ID=(\d+)', first).group(1)
        seen = ''
        while 't =' not in seen:  # the run is under way (or over: a host too slow for it)
            chunk = proc.stderr.read(80)
            if not chunk:
                proc.wait()
                return proc.returncode, experiment_lines(seen), seen
            seen += chunk
        other = subprocess.Popen([sys.executable, str(HELPERS / peer[0]), *peer[1:]],
                                 stdout=subprocess.PIPE, text=True,
                                 env=dict(os.environ, ROS_DOMAIN_ID=domain))
        proc.wait(timeout=120)  # (communicate() would skip what read() buffered)
        rest = proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
        if other is not None:
            other.kill()
            other.wait()
    # what came with the first progress line belongs to the run too (a run that failed at
    # once wrote its last line there)
    rest = seen + rest
    # experiment's own lines, not its progress, nor what a watchdog process (the recorder's)
    # writes on the same stderr, maybe after experiment's last line
    return proc.returncode, experiment_lines(rest), rest


def experiment_lines(text: str) -> list[str]:
    """experiment's own lines of ``text`` (at least ''), without its progress lines."""
    return [line for line in text.splitlines() if line.startswith('experiment: ')
            and not line.startswith('experiment: t = ')] or ['']


def demoted_first(time_mode: str, last_line: str) -> bool:
    """A host too slow for 1 ms: the loop was demoted before the peer came (the run stopped
    naming the process, or its verdict names the watchdog)."""
    return time_mode == 'real_time' and bool(re.match(
        r'experiment: (\w+: runaway|the loop failed: runaway watchdog)', last_line))


@pytest.mark.parametrize('forged', ['run_complete', 'diagnostics'])
def test_a_forged_end_of_run_or_status_fails_the_run_naming_the_forger(tmp_path, forged):
    code, lines, rest = run_with_a_peer(tmp_path, 'real_time', ['forger.py', forged])
    assert code == 1, rest  # never the forged "complete" (exit 0 after 0.3 s)
    if demoted_first('real_time', lines[-1]):
        return
    assert 'intruder' in lines[-1] and '/forger' in lines[-1], rest
    assert 'Traceback' not in rest


@pytest.mark.parametrize('time_mode', ['lock_step', 'real_time'])
def test_a_rogue_commander_fails_the_run_naming_it(tmp_path, time_mode):
    code, lines, rest = run_with_a_peer(tmp_path, time_mode, ['rogue_commander.py', time_mode])
    assert code == 1, rest
    if demoted_first(time_mode, lines[-1]):
        return
    assert 'intruder' in lines[-1] and '/rogue_commander' in lines[-1], rest
    assert '/joint_commands' in lines[-1] and 'Traceback' not in rest
    assert '100%' not in rest  # stopped long before the 20 s hold is over


@pytest.mark.parametrize('time_mode', ['lock_step', 'real_time'])
@pytest.mark.parametrize('role, topic', [('controller', '/joint_commands'),
                                         ('plant', '/joint_states')])
def test_a_second_node_under_a_graph_nodes_name_fails_the_run(tmp_path, time_mode, role,
                                                               topic):
    code, lines, rest = run_with_a_peer(tmp_path, time_mode, ['impostor.py', role, time_mode])
    assert code == 1, rest
    if demoted_first(time_mode, lines[-1]):
        return
    assert 'intruder' in lines[-1] and 'a second writer' in lines[-1], rest
    assert f'writers named /{role}' in lines[-1] and topic in lines[-1], rest
    assert 'Traceback' not in rest and '100%' not in rest


def test_the_real_time_plant_goes_safe_by_itself_when_another_node_commands(tmp_path):
    import rclpy
    from graph_support import (
        SEPARATE,
        GraphProcesses,
        commands_or_runaway,
        parameter_file,
        real_time_observer_runner,
        runaway_text,
    )

    from scara_smc.experiment.graph_calls import wait_until
    from scara_smc.experiment.observer import ExperimentObserver, start_experiment
    from scara_smc.nodes.streams import experiment_streams
    params = parameter_file(tmp_path / 'p.yaml', {'time_mode': 'real_time',
                                                  'diagnostics_period': 0.1,
                                                  'path': {'hold_duration': 20.0}},
                            plant={'autostart': False})
    rclpy.init()
    observer = ExperimentObserver(experiment_streams('joint_state', lock_step=False))
    runner = real_time_observer_runner(observer)
    graph = GraphProcesses(SEPARATE, params, tmp_path)
    rogue = None
    try:
        start_experiment(observer, 30.0, 0.2, alive=graph.check_alive)
        if runaway := commands_or_runaway(observer, 200, 30.0, alive=graph.check_alive):
            assert 'demoted to SCHED_OTHER' in runaway  # a host too slow for 1 ms
            return
        rogue = subprocess.Popen([sys.executable, str(HELPERS / 'rogue_commander.py'), 'real_time'],
                                 stdout=subprocess.PIPE, text=True)
        assert rogue.stdout.readline().strip() == 'ready'
        status = lambda: observer.latest_status('plant: loop') or {}  # noqa: E731
        wait_until(lambda: status().get('_message', '').startswith('intruder'), 20.0,
                   lambda: str(status()), alive=graph.check_alive)
        assert '/rogue_commander publishes on /joint_commands' in status()['_message']
        # the controller still commands (unless a loaded host got it demoted): the plant
        # ignores every command
        wait_until(lambda: int(status().get('ignored_commands', 0)) > 100
                   or bool(runaway_text(observer)), 20.0,
                   lambda: str(status()), alive=graph.check_alive)
        assert status()['torque_off'] == 'True'
        assert 'safe torque off, commands ignored' in graph.log('plant')
    finally:
        if rogue is not None:
            rogue.kill()
            rogue.wait()
        codes = graph.stop()
        runner.stop()
        observer.destroy_node()
        rclpy.try_shutdown()
    assert codes == dict.fromkeys(SEPARATE, 0), codes  # each stopped in order, none killed


# the spellings rcl reads as the same domain (strtoul with base 0)
SPELLINGS = [str, hex, lambda n: '0' + format(n, 'o'), lambda n: f' {n}', lambda n: f'+{n}']


@pytest.mark.parametrize('spelling', SPELLINGS, ids=['decimal', 'hex', 'octal', 'space', 'plus'])
def test_a_domain_another_run_holds_is_refused(tmp_path, spelling):
    from scara_smc.nodes.ros_env import claim_domain_id
    held = claim_domain_id()  # held by this test session from here on
    proc = subprocess.run([str(BIN / 'experiment'), '--runs-dir', str(tmp_path), '--quiet'],
                          capture_output=True, text=True, timeout=60,
                          env=dict(ENV, ROS_DOMAIN_ID=spelling(held)))
    assert proc.returncode == 2, proc.stderr
    assert f'ROS_DOMAIN_ID={spelling(held)}' in proc.stderr and 'is in use' in proc.stderr
    assert not any(tmp_path.iterdir())  # nothing started, nothing written


@pytest.mark.parametrize('text, domain', [
    ('221', 221), (' 221', 221), ('+221', 221), ('0xDD', 221), ('0335', 221), ('00221', 145),
    ('42abc', 42), ('', None), ('abc', ValueError), (' ', ValueError), ('0x', ValueError),
    ('-3', ValueError)])
def test_the_domain_id_is_read_as_rcl_reads_it(text, domain):
    from scara_smc.nodes.ros_env import rcl_domain_id
    if domain is ValueError:
        with pytest.raises(ValueError, match='ROS_DOMAIN_ID'):
            rcl_domain_id(text)
    else:
        assert rcl_domain_id(text) == domain


def test_other_namespaces_may_write_on_diagnostics_and_the_graphs_own_namespace_may_not():
    """A graph in /arm1 shares /diagnostics with the graphs of other namespaces; a node of
    another name inside /arm1 is an intruder there, and is named with what was expected."""
    from scara_smc.nodes.graph import Writers
    writers = Writers(frozenset({'/arm1/plant', '/arm1/controller'}), outside='/arm1')
    assert writers.allow('/arm1/plant') and writers.allow('/arm2/plant')
    assert writers.allow('/rviz')
    assert not writers.allow('/arm1/rogue') and not writers.allow('/arm1/sub/plant')
    assert str(writers) == '/arm1/controller, /arm1/plant, or a node outside /arm1'
    root = Writers(frozenset({'/plant'}))
    assert root.allow('/plant') and not root.allow('/arm2/plant')
