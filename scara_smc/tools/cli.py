"""Command-line pieces shared by the scara_smc tools."""
from __future__ import annotations

import argparse
from typing import Any

from scara_smc import parameters


def parse_override(text: str) -> tuple[str, Any]:
    """'name=value' or 'node:name=value' to (key, value); the value is read as rcl reads a
    YAML value (parameters.load_yaml)."""
    key, sep, raw = text.partition('=')
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected name=value, got '{text}'")
    try:
        return key.strip(), parameters.load_yaml(raw, f'--set {text}')
    except parameters.ParameterError as error:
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
