"""The executables' entry points (scara_smc.entry): one per console script, each naming a
tool's main that exists."""
import ast
import importlib
from pathlib import Path

import scara_smc.entry as entry

SETUP = Path(__file__).resolve().parents[1] / 'setup.py'


def _console_scripts() -> dict[str, str]:
    tree = ast.parse(SETUP.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    lines = [element.value for element in value.elts]
                    return dict(line.replace(' ', '').split('=') for line in lines)
    raise AssertionError('no console_scripts in setup.py')


def test_every_console_script_goes_through_an_entry_point_of_its_own_name():
    scripts = _console_scripts()
    assert scripts and all(target == f'scara_smc.entry:{name}'
                           for name, target in scripts.items()), scripts
    assert set(entry.TARGETS) == set(scripts)
    for name, target in entry.TARGETS.items():
        assert callable(getattr(entry, name)), name
        module_name, _, function = target.partition(':')
        assert callable(getattr(importlib.import_module(module_name), function)), name


def test_the_entry_module_imports_only_the_standard_library():
    imported = {alias.name.split('.')[0]
                for node in ast.walk(ast.parse(Path(entry.__file__).read_text()))
                if isinstance(node, (ast.Import, ast.ImportFrom))
                for alias in node.names}
    assert imported == {'importlib', 'os', 'signal', 'sys'}
