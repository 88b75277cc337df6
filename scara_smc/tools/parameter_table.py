"""The parameter reference page (docs/parameters.md) from config/parameter_definitions.yaml.

Run: ``python -m scara_smc.tools.parameter_table`` writes the page; ``--check`` exits 1 if
the page is stale (test_parameters does the same).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from scara_smc.params import definitions

PAGE = Path(__file__).resolve().parents[2] / 'docs' / 'parameters.md'

INTRODUCTION = """\
# Parameters reference

Generated from `config/parameter_definitions.yaml` by `python -m
scara_smc.tools.parameter_table` (a test fails while this page is stale): every parameter once,
with the nodes that declare it, its default (and the node sections that differ), what it
allows (type, bounds, unit) and what it means.

Defaults: each parameter's `default_value` in the definitions (and its `node_defaults`,
where a node has its own), which the nodes declare; `config/scara_smc.yaml` (installed to
`share/scara_smc/config/`) is the same values as a parameter file. Override with a
parameter file of your own (`--params-file`) or single values (`--set NAME=VALUE`, or
`--set NODE:NAME=VALUE` for one node; `-p NAME:=VALUE` under `ros2 run`). Every value is
checked against its definition, and a bad one stops the tool with one line naming the
parameter, the value and what is allowed (exit code 2). A value given twice in one section
of a file, a section that names no node of the run, `use_sim_time` given with `--set` and
`qos_overrides.*` are refused the same way: they would be read and not applied.

When a parameter may change: *set while the node is unconfigured* parameters are fixed by
the run from configure to cleanup (`ros2 param set` refuses them then); *settable until the
node's first sample* are run controls; *tunable at runtime* take effect at the next sample.
"""


def table() -> str:
    """One markdown table row per parameter: name, nodes, default (and the node sections that
    differ), allowed values, meaning."""
    lines = ['| parameter | nodes | default | allowed | description |',
             '|---|---|---|---|---|']
    for name, d in definitions.definitions().items():
        values = ([f'`{d.default_value}`'] if d.default_value is not None else []) + [
            f"{node}: `{value!s}`" if value != '' else f"{node}: `''`"
            for node, value in d.node_defaults.items()]
        default = '; '.join(values)
        tunable = (' (set while the node is unconfigured)' if d.read_only
                   else " (settable until the node's first sample)" if d.run_control
                   else ' (tunable at runtime)')
        lines.append(f"| `{name}` | {', '.join(d.nodes)} | {default} | {d.allowed()} | "
                     f"{' '.join(d.description.split())}{tunable} |")
    return '\n'.join(lines)


def page() -> str:
    """docs/parameters.md as it must read."""
    return f'{INTRODUCTION}\n{table()}\n'


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='parameter_table', description=__doc__.splitlines()[0])
    parser.add_argument('--check', action='store_true', help='exit 1 if the page is stale')
    args = parser.parse_args(argv)
    if args.check:
        stale = not PAGE.is_file() or PAGE.read_text() != page()
        print(f'{PAGE}: ' + ('stale' if stale else 'current'), file=sys.stderr)
        return 1 if stale else 0
    PAGE.write_text(page())
    print(f'wrote {PAGE}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
