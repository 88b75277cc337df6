"""The executables' entry points (scara_smc.entry): one per console script, each naming a
tool's main that exists."""
import ast
import importlib
import importlib.metadata
import runpy
import signal
from pathlib import Path

import pytest

import scara_smc.entry as entry
from scara_smc import registry

SETUP = Path(__file__).resolve().parents[1] / 'setup.py'


def _console_scripts() -> dict[str, str]:
    """The console scripts of the installed package (setup.py's, as it was built)."""
    return {e.name: e.value.replace(' ', '') for e in
            importlib.metadata.distribution('scara_smc').entry_points
            if e.group == 'console_scripts'}


def test_every_console_script_goes_through_an_entry_point_of_its_own_name():
    scripts = _console_scripts()
    assert scripts and all(target == f'scara_smc.entry:{name}'
                           for name, target in scripts.items()), scripts
    assert set(entry.TARGETS) == set(scripts)
    # setup.py reads the registry's file before the package is installed
    assert "'registry.py'" in SETUP.read_text()
    assert runpy.run_path(registry.__file__)['package_targets']() == entry.TARGETS
    for name, target in entry.TARGETS.items():
        assert callable(getattr(entry, name)), name
        module_name, _, function = target.partition(':')
        assert callable(getattr(importlib.import_module(module_name), function)), name


def _imported(module) -> set[str]:
    tree = ast.parse(Path(module.__file__).read_text())
    return {(node.module if isinstance(node, ast.ImportFrom) else alias.name).split('.')[0]
            for node in ast.walk(tree) if isinstance(node, (ast.Import, ast.ImportFrom))
            for alias in node.names} - {'__future__'}


def test_the_entry_module_imports_only_the_standard_library():
    # and the registry, which setup.py reads before the package is installed
    assert _imported(entry) == {'importlib', 'os', 'signal', 'sys', 'scara_smc'}
    # (only modules every interpreter has loaded before it runs a script: no start-up cost)
    assert _imported(registry) <= {'importlib', 'collections', 'functools'}


def test_a_signal_turned_into_an_import_error_by_a_c_extension_loader_is_still_one_line(
        tmp_path, monkeypatch, capsys):
    """rclpy's loader (rpyutils.import_c_library) re-raises whatever its extension's import
    raised as ImportError('initialization failed'), a signal's exception included."""
    (tmp_path / 'loads_an_extension.py').write_text(
        'from scara_smc.entry import Interrupted\n'
        'try:\n'
        '    raise Interrupted(2)\n'
        'except Interrupted as error:\n'
        "    raise ImportError('initialization failed') from error\n")
    (tmp_path / 'fails_to_import.py').write_text("raise ImportError('no such thing')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(entry, '_received', [])  # (no signal taken before)
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        assert entry.run('tool', 'loads_an_extension:main') == 130
        assert capsys.readouterr().err == ('tool: interrupted (SIGINT) while starting; '
                                           'nothing was started\n')
        with pytest.raises(ImportError, match='no such thing'):  # a real failure stays one
            entry.run('tool', 'fails_to_import:main')
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def test_a_failure_that_follows_a_swallowed_signal_is_the_signal(tmp_path, monkeypatch, capsys):
    """A C extension that swallows the signal's exception and fails with an error of its own
    and no cause (numpy: 'PyCapsule_Import could not import module "datetime"')."""
    (tmp_path / 'swallows_the_signal.py').write_text(
        'import signal\n'
        'try:\n'
        '    signal.raise_signal(signal.SIGTERM)\n'
        'except BaseException:\n'
        '    pass\n'
        'raise ImportError(\'PyCapsule_Import could not import module "datetime"\')\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(entry, '_received', [])
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        assert entry.run('tool', 'swallows_the_signal:main') == 143
        assert capsys.readouterr().err == ('tool: interrupted (SIGTERM) while starting; '
                                           'nothing was started\n')
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def test_a_signal_whose_exception_python_drops_still_ends_the_tool(tmp_path, monkeypatch,
                                                                   capsys):
    """A signal whose handler runs in a callback that cannot raise (a __del__, a weakref
    callback: the import system frees its module locks in one) is printed "Exception
    ignored" by Python and dropped; the entry point delivers it again, and the tool ends
    with 130 instead of running on."""
    (tmp_path / 'drops_a_signal.py').write_text(
        'import os, signal\n'
        'class Freed:\n'
        '    def __del__(self):\n'
        '        os.kill(os.getpid(), signal.SIGINT)  # its handler runs here\n'
        'Freed()\n'
        'import time\n'
        'def main():  # a tool at work (the alarm may come in its first milliseconds)\n'
        '    time.sleep(1.0)\n'
        '    return 0\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    monkeypatch.setattr('sys.unraisablehook', __import__('sys').unraisablehook)
    monkeypatch.setattr(entry, '_received', [])
    try:
        assert entry.run('tool', 'drops_a_signal:main') == 130
        assert 'tool: interrupted (SIGINT)' in capsys.readouterr().err
        assert entry.signal_received() == signal.SIGINT
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
