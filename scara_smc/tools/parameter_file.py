"""Write config/scara_smc.yaml, the parameter definitions' defaults as a ROS parameter file.

The nodes declare these defaults themselves; the file is for users, to copy and change, and
to pass with ``--ros-args --params-file``. Every value goes under ``/**`` (each node reads
the ones it declares); a ``node_defaults`` entry becomes that node's section.

    python -m scara_smc.tools.parameter_file            # rewrite the file in the source tree
    python -m scara_smc.tools.parameter_file --check    # exit 1 if it is not current
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import yaml

from scara_smc.params import definitions, parameters

HEADER = """\
# scara_smc: the experiment of Erbatur, Sabanovic and Kaynak (1996), "Robot Trajectory
# Control in Cartesian Space with Sliding Modes", Section IV.
#
# Written by `python -m scara_smc.tools.parameter_file` from parameter_definitions.yaml
# beside this file, which gives each parameter's default, type, unit, allowed range, meaning
# and the paper's equation or table: change the defaults there. This file is those defaults
# in ROS parameter-file form, to copy and change: `--ros-args --params-file FILE`. Values
# under /** are read by every node that declares them (the others ignore them); the node
# sections hold only what differs between nodes. A node's own section beats `-p` on the
# command line when it comes first (rclcpp#953), so everything a user may want to change
# with `-p` is under /**.
"""
COMMENT_COLUMN = 40


def _flow(value: Any) -> str:
    return yaml.safe_dump(value, default_flow_style=True, width=1000).strip().removesuffix(
        '...').strip()


def _section(name: str, entries: dict[str, tuple[Any, str]]) -> list[str]:
    """A section of dotted names -> (value, comment), nested as ROS reads it."""
    lines = [f'{name}:', '  ros__parameters:']
    open_groups: list[str] = []
    for dotted, (value, comment) in entries.items():
        *groups, key = dotted.split('.')
        common = 0
        while (common < len(groups) and common < len(open_groups)
               and groups[common] == open_groups[common]):
            common += 1
        for depth in range(common, len(groups)):
            lines.append(f"{'  ' * (depth + 2)}{groups[depth]}:")
        open_groups = groups
        text = f"{'  ' * (len(groups) + 2)}{key}: {_flow(value)}"
        if comment:
            text = f'{text:<{COMMENT_COLUMN}}# {comment}' if len(text) < COMMENT_COLUMN - 1 \
                else f'{text}  # {comment}'
        lines.append(text)
    return lines


def text() -> str:
    """The file's text, from definitions.definitions()."""
    shared: dict[str, tuple[Any, str]] = {}
    per_node: dict[str, dict[str, tuple[Any, str]]] = {}
    for name, definition in definitions.definitions().items():
        if definition.default_value is None:
            continue
        choices = definition.choices
        comment = definition.unit or (' | '.join(map(str, choices)) if choices else '')
        shared[name] = (definition.default_value, comment)
        for node, value in definition.node_defaults.items():
            per_node.setdefault(node, {})[name] = (value, comment)
    lines = _section('/**', shared)
    for node in sorted(per_node):
        lines += ['', *_section(node, per_node[node])]
    return HEADER + '\n'.join(lines) + '\n'


def source_path() -> Path:
    """config/scara_smc.yaml in the source tree this module belongs to."""
    return (Path(__file__).resolve().parents[2] / 'config'
            / parameters.DEFAULT_PARAMETER_FILE)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--check', action='store_true',
                        help='exit 1 if the file differs from what the definitions give')
    args = parser.parse_args(argv)
    path, wanted = source_path(), text()
    if args.check:
        current = path.read_text() if path.is_file() else ''
        if current != wanted:
            print(f'{path} is not current: run python -m scara_smc.tools.parameter_file',
                  file=sys.stderr)
            return 1
        return 0
    path.write_text(wanted)
    print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
