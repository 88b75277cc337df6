"""Command-line pieces shared by the scara_smc tools."""
from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import Any, Callable

from scara_smc.params import errors, parameter_files


def parse_override(text: str) -> tuple[str, Any]:
    """'name=value' or 'node:name=value' to (key, value); the value is read as rcl reads a
    YAML value (parameter_files.load_yaml)."""
    key, sep, raw = text.partition('=')
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected name=value, got '{text}'")
    try:
        return key.strip(), parameter_files.load_yaml(raw, f'--set {text}')
    except errors.ParameterError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def add_parameter_arguments(parser: argparse.ArgumentParser) -> None:
    """--params-file FILE (repeatable) and --set [node:]name=value (repeatable)."""
    parser.add_argument('--params-file', action='append', default=[], metavar='FILE',
                        help='ROS parameter file applied over the package defaults '
                             '(repeatable; later files win)')
    parser.add_argument('--set', action='append', default=[], type=parse_override,
                        metavar='[NODE:]NAME=VALUE', dest='overrides',
                        help='override one parameter for every node that declares it, or for '
                             'one node with NODE:NAME (value in YAML syntax, e.g. '
                             '--set chattering_free_smc.update_gain=[0.05,0.065])')


def at_least(minimum: float, kind: Callable[[str], Any] = int) -> Callable[[str], Any]:
    """An argparse type: a finite ``kind`` (int or float) >= ``minimum``, else an error
    naming the value (argparse adds the option's name)."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            what = 'an integer' if kind is int else 'a number'
            raise argparse.ArgumentTypeError(f"'{text}' is not {what}") from None
        if not math.isfinite(value) or value < minimum:
            raise argparse.ArgumentTypeError(f"'{text}': must be >= {minimum:g}")
        return value
    parse.__name__ = f'{kind.__name__} >= {minimum:g}'
    return parse


def name_list(text: str) -> list[str]:
    """An argparse type: a comma-separated list of at least one name."""
    names = [name.strip() for name in text.split(',') if name.strip()]
    if not names:
        raise argparse.ArgumentTypeError('an empty list: give at least one name')
    return names


def new_folder(text: str) -> Path:
    """An argparse type: a folder that does not exist yet and can be created (its missing
    parents too), else an error saying why, before anything starts."""
    if not text.strip():
        raise argparse.ArgumentTypeError('an empty path')
    path = Path(text)
    if path.exists() or path.is_symlink():
        raise argparse.ArgumentTypeError(f'{text} exists already (a bag is never overwritten)')
    ancestor = path.absolute().parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise argparse.ArgumentTypeError(f'cannot create {text}: {ancestor} is not a folder')
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f'cannot create {text}: {ancestor} is not writable')
    return path
