"""The package's shape: folders that import each other in one direction only, modules of
a size a reader takes in, and one place that steps the closed loop."""
import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / 'scara_smc'
MAX_MODULE_LINES = 400
GENERATED = 'do not edit'  # the generated modules say so in their docstring


def _folder(path: Path) -> str:
    parts = path.relative_to(PACKAGE).parts
    return parts[0] if len(parts) > 1 else ''


def _imported_folders(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = ([node.module] if isinstance(node, ast.ImportFrom) and node.module
                 else [a.name for a in node.names] if isinstance(node, ast.Import) else [])
        for name in names:
            parts = name.split('.')
            if parts[0] == 'scara_smc' and len(parts) > 1 and (PACKAGE / parts[1]).is_dir():
                found.add(parts[1])
    return found


def test_no_two_folders_import_each_other_even_through_others():
    edges: dict[str, set[str]] = {}
    for path in PACKAGE.rglob('*.py'):
        folder = _folder(path)
        if folder:
            edges.setdefault(folder, set()).update(_imported_folders(path) - {folder})
    seen: dict[str, int] = {}  # 1: on the path being walked, 2: done

    def walk(folder: str, trail: list[str]) -> None:
        seen[folder] = 1
        for other in sorted(edges.get(folder, ())):
            assert seen.get(other) != 1, ' -> '.join([*trail, folder, other])
            if other not in seen:
                walk(other, [*trail, folder])
        seen[folder] = 2

    for folder in sorted(edges):
        if folder not in seen:
            walk(folder, [])
    assert 'core' in edges and not edges['core'], edges['core']  # the core imports no folder


def test_no_hand_written_module_is_longer_than_a_reader_takes_in():
    long = {str(path.relative_to(PACKAGE)): count for path in PACKAGE.rglob('*.py')
            if (count := len(path.read_text().splitlines())) > MAX_MODULE_LINES
            and GENERATED not in path.read_text()[:400]}
    assert not long, long


def test_the_law_is_stepped_in_one_place_for_every_run():
    """simulate, the sweep and the tests step the loop through sim.closed_loop.ClosedLoop;
    the controller node through rt.controller_loop (core.laws.Controller)."""
    stepping = {str(path.relative_to(PACKAGE)) for path in PACKAGE.rglob('*.py')
                if 'checked_step(' in path.read_text()}
    assert stepping == {'sim/closed_loop.py', 'core/laws/__init__.py'}, stepping
    updating = {str(path.relative_to(PACKAGE)) for path in PACKAGE.rglob('*.py')
                if 'law.update(' in path.read_text()}
    assert updating <= {'rt/controller_loop.py'}, updating
