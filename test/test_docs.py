"""The documentation cannot rot: the site builds with ``mkdocs build --strict`` (no warning,
no broken link, no page left out of the navigation), every shell block marked
``<!-- run -->`` runs, and every command of a block marked ``<!-- check -->`` names an
executable whose ``--help`` exits 0 and lists each option the command uses."""
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
from graph_support import BIN

from scara_smc.entry import TARGETS
from scara_smc.nodes.ros_env import without_domain_id

ROOT = Path(__file__).resolve().parent.parent
VENV_BIN = Path(sys.executable).parent  # the interpreter's tools: mkdocs, ruff, pytest...
PAGES = [ROOT / 'README.md', *sorted((ROOT / 'docs').glob('*.md'))]
BLOCK = re.compile(r'<!-- (run|check) -->\n```(?:sh|bash)\n(.*?)```', re.S)
RUN_TIMEOUT_S = 600


def blocks(kind: str) -> list[tuple[str, str]]:
    """(page:line, text) of every shell block marked ``kind``."""
    found = []
    for page in PAGES:
        text = page.read_text()
        for match in BLOCK.finditer(text):
            if match.group(1) == kind:
                line = text.count('\n', 0, match.start()) + 1
                found.append((f'{page.relative_to(ROOT)}:{line}', match.group(2)))
    return found


def commands(block: str) -> list[list[str]]:
    """The block's commands, one word list each (comments dropped, '&&' chains split)."""
    found = []
    for line in block.replace('\\\n', ' ').splitlines():  # continued lines joined
        line = line.split(' #', 1)[0].strip().rstrip('&').strip()
        if not line or line.startswith('#'):
            continue
        for part in line.split('&&'):
            found.append(shlex.split(part.strip()))
    return found


def test_the_site_builds_strict_with_every_page_in_its_navigation(tmp_path):
    proc = subprocess.run([str(VENV_BIN / 'mkdocs'), 'build', '--strict', '--site-dir',
                           str(tmp_path / 'site')], cwd=ROOT, capture_output=True, text=True,
                          timeout=300, env={**os.environ, 'NO_MKDOCS_2_WARNING': '1'})
    assert proc.returncode == 0, proc.stderr
    assert 'WARNING' not in proc.stderr, proc.stderr
    built = {p.parent.name for p in (tmp_path / 'site').glob('*/index.html')}
    pages = {p.stem for p in (ROOT / 'docs').glob('*.md')} - {'index'}
    assert pages <= built, pages - built


def test_the_readme_is_short_and_opens_with_its_two_checked_commands():
    lines = (ROOT / 'README.md').read_text().splitlines()
    assert len(lines) <= 200
    assert lines[2] == '<!-- check -->'  # the two commands, checked below
    assert len((ROOT / 'BENCHMARKS.md').read_text().splitlines()) <= 250


def _help(words: list[str]) -> tuple[str, list[str]] | None:
    """(help text, the options the command uses) for a command of the package, or None for
    one that is not (ros2's own verbs, shell built-ins)."""
    if words[:3] == ['ros2', 'run', 'scara_smc']:
        words = [str(BIN / words[3]), *words[4:]]
    executable = words[0]
    if executable == './scripts/bootstrap':
        assert os.access(ROOT / 'scripts' / 'bootstrap', os.X_OK)
        return None
    if not executable.startswith(('.venv/bin/', str(VENV_BIN), str(BIN))):
        return None
    name = Path(executable).name
    path = BIN / name if name in TARGETS else VENV_BIN / name  # (a venv, or a colcon install)
    assert path.exists(), f'{executable}: no such executable'
    used = words[1:words.index('--ros-args')] if '--ros-args' in words else words[1:]
    # the help of the command as given up to its first option (a subcommand's, as
    # `mkdocs build --help`; a tool's positional arguments do not change it)
    first = next((i for i, w in enumerate(used) if w.startswith('-') and w != '-m'), len(used))
    proc = subprocess.run([str(path), *used[:first], '--help'], capture_output=True,
                          text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0, f'{" ".join(words)}: --help exits {proc.returncode}'
    return proc.stdout, [w.split('=')[0] for w in used if w.startswith('--')]


@pytest.mark.parametrize('where, block', blocks('check'), ids=lambda v: v.split('\n')[0])
def test_every_checked_command_names_options_its_tool_has(where, block):
    for words in commands(block):
        checked = _help(words)
        if checked is None:
            continue
        text, options = checked
        missing = [option for option in options if option not in text]
        assert not missing, f'{where}: {" ".join(words)}: {missing} not in its --help'


@pytest.mark.parametrize('where, block', blocks('run'), ids=lambda v: v.split('\n')[0])
def test_every_runnable_block_runs(where, block, tmp_path):
    """In a scratch folder with the environment linked in, as a reader would type it: its
    .venv/bin holds the package's executables (where this installation has them) and the
    interpreter's tools."""
    bin_folder = tmp_path / '.venv' / 'bin'
    bin_folder.mkdir(parents=True)
    for name in TARGETS:
        (bin_folder / name).symlink_to(BIN / name)
    for tool in VENV_BIN.iterdir():
        if not (bin_folder / tool.name).exists():
            (bin_folder / tool.name).symlink_to(tool)
    (tmp_path / 'scripts').symlink_to(ROOT / 'scripts')
    proc = subprocess.run(['bash', '-euo', 'pipefail', '-c', block], cwd=tmp_path,
                          capture_output=True, text=True, timeout=RUN_TIMEOUT_S,
                          env=without_domain_id())  # each experiment claims its own
    assert proc.returncode == 0, f'{where}:\n{block}\n{proc.stdout[-2000:]}{proc.stderr[-3000:]}'
    assert 'Traceback' not in proc.stderr, proc.stderr


def test_there_are_blocks_of_both_kinds():
    assert blocks('run') and blocks('check')
