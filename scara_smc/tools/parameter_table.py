"""Print the parameter reference (markdown) from parameter_definitions.yaml."""
from __future__ import annotations

from scara_smc.params import parameters


def table() -> str:
    """One markdown table row per parameter: name, nodes, default (and the node sections that
    differ), allowed values, meaning."""
    lines = ['| parameter | nodes | default | allowed | description |',
             '|---|---|---|---|---|']
    for name, d in parameters.definitions().items():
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


def main() -> None:
    print(table())


if __name__ == '__main__':
    main()
