"""The launch file (launch/scara_smc.launch.py) for ``ros2 launch``: what it starts, and, where
launch_ros is installed (a ROS 2 Jazzy install; PyPI carries no launch), a run of it."""
import ast
import importlib.metadata
import importlib.util
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from scara_smc import registry

ROOT = Path(__file__).resolve().parent.parent
LAUNCH_FILE = ROOT / 'launch' / 'scara_smc.launch.py'


def _calls(tree: ast.AST, name: str) -> list[ast.Call]:
    return [node for node in ast.walk(tree) if isinstance(node, ast.Call)
            and getattr(node.func, 'id', getattr(node.func, 'attr', None)) == name]


def _keyword(call: ast.Call, name: str):
    return next((k.value for k in call.keywords if k.arg == name), None)


def test_the_launch_file_starts_the_package_s_own_executables_and_is_documented():
    tree = ast.parse(LAUNCH_FILE.read_text())
    scripts = {e.name for e in importlib.metadata.distribution('scara_smc').entry_points
               if e.group == 'console_scripts'}
    started = set()
    for call in _calls(tree, 'Node'):
        executable = _keyword(call, 'executable')
        if isinstance(executable, ast.Attribute):  # spec.name: one per node of the registry
            assert ast.unparse(_keyword(call, 'package')) == 'spec.package'
            started |= set(registry.node_names())
        else:
            assert ast.literal_eval(_keyword(call, 'package')) == 'scara_smc'
            started.add(ast.literal_eval(executable))
        assert _keyword(call, 'condition') is not None  # a process each, or one
    assert 'registry.graph_nodes()' in ast.unparse(tree)
    assert started == {'plant', 'trajectory', 'controller', 'composed'} and started <= scripts
    arguments = {ast.literal_eval(call.args[0]) for call in _calls(tree, 'DeclareLaunchArgument')}
    readme = (ROOT / 'docs' / 'ros2.md').read_text()  # the ROS 2 usage page
    assert arguments == {'params_file', 'composed', 'namespace', 'autostart'}
    assert 'ros2 launch scara_smc scara_smc.launch.py' in readme
    assert all(f'{name}:=' in readme for name in arguments)
    assert "glob('launch/*.launch.py')" in (ROOT / 'setup.py').read_text()


@pytest.mark.skipif(importlib.util.find_spec('launch_ros') is None,
                    reason='launch_ros is not installed (it comes with ROS 2 Jazzy, not PyPI)')
def test_the_launch_file_runs_the_experiment_and_stops_on_ctrl_c(tmp_path):
    params = tmp_path / 'short.yaml'
    params.write_text('/**:\n  ros__parameters:\n    path:\n      hold_duration: 0.1\n')
    code = ('import sys, launch\n'
            'from launch.actions import IncludeLaunchDescription\n'
            'from launch.launch_description_sources import PythonLaunchDescriptionSource\n'
            'service = launch.LaunchService()\n'
            'service.include_launch_description(IncludeLaunchDescription('
            'PythonLaunchDescriptionSource(sys.argv[1]), launch_arguments=[('
            "'params_file', sys.argv[2]), ('composed', 'true')]))\n"
            'sys.exit(service.run())\n')
    proc = subprocess.Popen([sys.executable, '-c', code, str(LAUNCH_FILE), str(params)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    output = []
    try:
        deadline = time.monotonic() + 60
        while not any('experiment complete' in line for line in output):
            line = proc.stdout.readline()
            assert line or proc.poll() is None, ''.join(output)
            output.append(line)
            assert time.monotonic() < deadline, ''.join(output)
        os.killpg(proc.pid, signal.SIGINT)
        rest, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    text = ''.join(output) + rest
    assert 'experiment complete: 2101 samples' in text, text
    assert 'process has finished cleanly' in text and 'Traceback' not in text, text
