"""One registry of the graph's nodes (scara_smc.registry): a node of another package, added
to it through its entry point and nothing else, is started, driven and recorded by
``experiment`` (a process of its own, or in ``composed``) and started by the launch file."""
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from graph_support import BIN, installed_distribution
from rosbags.highlevel import AnyReader

from scara_smc import registry
from scara_smc.nodes.ros_env import without_domain_id

HELPERS = Path(__file__).resolve().parent / 'helpers'
ROOT = HELPERS.parent.parent
TOPIC = '/beacon/hello'


@pytest.fixture(scope='module')
def plugin_env(tmp_path_factory):
    """An environment in which the helper node is an installed distribution's: its entry
    point in the registry's group and its console script on PATH, as pip would leave them."""
    site = tmp_path_factory.mktemp('site')
    env = installed_distribution(site, 'throwaway_node', ['throwaway_node.py'],
                                 f'[{registry.ENTRY_POINT_GROUP}]\nbeacon = throwaway_node:SPEC\n'
                                 '\n[console_scripts]\nbeacon = throwaway_node:main\n',
                                 without_domain_id())
    scripts = site / 'bin'
    scripts.mkdir()
    script = scripts / 'beacon'
    script.write_text(f'#!{sys.executable}\nimport sys\nfrom scara_smc.entry import run\n'
                      "sys.exit(run('beacon', 'throwaway_node:main'))\n")
    script.chmod(0o755)
    env['PATH'] = os.pathsep.join([str(scripts), env['PATH']])
    return env


def _registered(env) -> list[str]:
    code = 'from scara_smc import registry; print(",".join(registry.node_names()))'
    return subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                          text=True, check=True).stdout.strip().split(',')


def test_the_registry_lists_the_package_s_nodes_and_a_registered_one_after_them(plugin_env):
    assert registry.node_names() == ('plant', 'trajectory', 'controller')
    assert _registered(plugin_env) == ['plant', 'trajectory', 'controller', 'beacon']


@pytest.mark.parametrize('composed', [False, True], ids=['processes', 'composed'])
def test_experiment_starts_drives_and_records_a_registered_node(plugin_env, tmp_path,
                                                                composed):
    proc = subprocess.run(
        [str(BIN / 'experiment'), '--runs-dir', str(tmp_path), '--name', 'beacon', '--quiet',
         '--no-animation', '--launcher', 'executables', '--set', 'path.hold_duration=0.1',
         *(['--composed'] if composed else [])],
        capture_output=True, text=True, timeout=600, env=plugin_env)
    assert proc.returncode == 0, proc.stderr
    run = tmp_path / 'beacon'
    metrics = json.loads((run / 'metrics.json').read_text())
    assert metrics['complete'] and not metrics['problems'], metrics['problems']
    assert metrics['message_counts'][TOPIC] == 1
    with AnyReader([run / 'bag']) as reader:
        [connection] = [c for c in reader.connections if c.topic == TOPIC]
        [(_, _, raw)] = list(reader.messages(connections=[connection]))
        said = reader.deserialize(raw, connection.msgtype).data
    assert said == 'beacon active: lock_step, T = 0.001 s'  # configured with the run's values
    # its parameters are the run's, stored with the others; its own process, or composed's
    assert 'beacon' in (run / 'parameters.yaml').read_text()
    logs = {p.name for p in (run / 'logs').iterdir()}
    assert ('beacon.log' in logs) != composed, logs


LAUNCH_STUBS = textwrap.dedent('''
    """Stand-ins for launch and launch_ros (a ROS install's, not on PyPI) that keep what the
    launch file asks them to start."""
    import sys, types

    class Recorded:
        def __init__(self, *args, **kwargs):
            self.args, self.kwargs = args, kwargs

    for name in ('launch', 'launch.actions', 'launch.conditions', 'launch.substitutions',
                 'launch_ros', 'launch_ros.actions', 'launch_ros.substitutions'):
        module = sys.modules[name] = types.ModuleType(name)
        for attribute in ('LaunchDescription', 'DeclareLaunchArgument', 'IfCondition',
                          'UnlessCondition', 'LaunchConfiguration', 'PathJoinSubstitution',
                          'PythonExpression', 'Node', 'FindPackageShare'):
            setattr(module, attribute, Recorded)
''')


def test_the_launch_file_starts_a_registered_node(plugin_env, tmp_path):
    (tmp_path / 'launch_stubs.py').write_text(LAUNCH_STUBS)
    code = textwrap.dedent('''
        import importlib.util, sys
        if importlib.util.find_spec('launch_ros') is None:
            import launch_stubs  # noqa: F401
        spec = importlib.util.spec_from_file_location('graph_launch', sys.argv[1])
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        description = module.generate_launch_description()
        entities = getattr(description, 'entities', None) or description.args[0]
        for entity in entities:
            kwargs = getattr(entity, 'kwargs', None)
            if kwargs is not None and 'executable' in kwargs:
                print(kwargs['package'], kwargs['executable'])
            elif hasattr(entity, 'node_executable'):
                print(entity.node_package, entity.node_executable)
    ''')
    env = dict(plugin_env, PYTHONPATH=os.pathsep.join([str(tmp_path), plugin_env['PYTHONPATH']]))
    launch_file = ROOT / 'launch' / 'scara_smc.launch.py'
    proc = subprocess.run([sys.executable, '-c', code, str(launch_file)], env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    started = set(proc.stdout.split('\n')) - {''}
    assert started == {'scara_smc plant', 'scara_smc trajectory', 'scara_smc controller',
                       'throwaway_node beacon', 'scara_smc composed'}, started
