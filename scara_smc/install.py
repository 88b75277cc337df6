"""Where the package's installed files are, found the way ROS finds them.

A colcon workspace puts the executables in ``install/scara_smc/lib/scara_smc/`` and the data
in ``install/scara_smc/share/scara_smc/`` (a deb: ``/opt/ros/jazzy/...``), both found through
the ament index (AMENT_PREFIX_PATH); a pip install into a virtual environment puts them in
the environment's ``bin/`` and ``share/scara_smc/``; a source checkout has ``config/``.
"""
from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

PACKAGE = 'scara_smc'


def _ament_prefix() -> Path | None:
    """The package's install prefix in the ament index, if it is there."""
    try:
        from ament_index_python.packages import (  # noqa: PLC0415 (optional dependency)
            PackageNotFoundError,
            get_package_prefix,
        )
    except ImportError:
        return None
    try:
        return Path(get_package_prefix(PACKAGE))
    except (PackageNotFoundError, OSError, ValueError):  # not installed, or no index
        return None


def share_path(filename: str) -> Path:
    """A file of the package's ``config/`` folder: in the ament index's share folder (colcon
    or apt), else in ``<prefix>/share`` of the running Python (pip), else in the checkout."""
    prefix = _ament_prefix()
    candidates = [prefix / 'share' / PACKAGE / 'config'] if prefix else []
    candidates.append(Path(sys.prefix) / 'share' / PACKAGE / 'config')
    candidates.append(Path(__file__).resolve().parent.parent / 'config')
    for folder in candidates:
        if (folder / filename).is_file():
            return folder / filename
    raise FileNotFoundError(f'{filename} not found in ' + ', '.join(map(str, candidates)))


def package_yaml(filename: str):
    """A YAML file of the package's ``config/`` (see share_path), parsed by libyaml when
    PyYAML was built with it (about 15x faster than the pure-Python parser; these files come
    with the package, so the parameter files' stricter loader is not needed)."""
    import yaml  # noqa: PLC0415 (not needed to find files)
    loader = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
    return yaml.load(share_path(filename).read_text(), Loader=loader)  # noqa: S506 (safe)


def _runnable(path: Path) -> bool:
    return path.is_file() and os.access(path, os.X_OK)


def executable(name: str) -> Path:
    """One of the package's executables (``experiment``, ``plant``...), as ``ros2 run``
    would find it: beside the running one of ours (so that one install runs its own), in
    ``lib/scara_smc`` of the ament index, beside the running Python (a virtual environment),
    then on PATH. FileNotFoundError saying how to install it."""
    candidates = []
    running = Path(sys.argv[0]) if sys.argv and sys.argv[0] else None
    if running is not None and running.is_file():
        candidates.append(running.resolve().parent / name)
    prefix = _ament_prefix()
    if prefix is not None:
        candidates.append(prefix / 'lib' / PACKAGE / name)
    candidates.append(Path(sys.executable).parent / name)
    for candidate in candidates:
        if _runnable(candidate):
            return candidate
    found = shutil.which(name)
    if found is None:
        raise FileNotFoundError(
            f'executable {name!r} of {PACKAGE} not found (looked in '
            + ', '.join(str(c.parent) for c in candidates) + ' and PATH); install the package: '
            'scripts/bootstrap, or colcon build and source install/setup.bash')
    return Path(found)
