"""The code passes the project's lint configuration (ruff.toml) and its type check (mypy,
setup.cfg)."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_ruff_finds_nothing():
    """ruff is a requirement (requirements.txt): missing, this fails rather than skips. The
    helper programs of the tests are files of their own (test/helpers), so it sees them."""
    proc = subprocess.run([sys.executable, '-m', 'ruff', 'check', '--no-cache', str(ROOT)],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_mypy_finds_nothing_in_the_package():
    """mypy is a requirement too: every module of the package type-checks (rclpy carries no
    types: its names are Any)."""
    proc = subprocess.run([sys.executable, '-m', 'mypy', '--no-incremental', 'scara_smc'],
                          capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
