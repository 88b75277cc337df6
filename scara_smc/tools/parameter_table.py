"""Print the parameter reference (markdown) from parameter_definitions.yaml and the defaults."""
from __future__ import annotations

from scara_smc.params import parameters


def table() -> str:
    """One markdown table row per parameter: name, nodes, default (and the node sections that
    differ), allowed values, meaning."""
    defaults = parameters.read_parameter_file(
        parameters.share_path(parameters.DEFAULT_PARAMETER_FILE))
    lines = ['| parameter | nodes | default | allowed | description |',
             '|---|---|---|---|---|']
    for name, d in parameters.definitions().items():
        shared = defaults.get('/**', {})
        values = ([f'`{shared[name]}`'] if name in shared else []) + [
            f"{node}: `{section[name]!s}`" if section[name] != '' else f"{node}: `''`"
            for node, section in defaults.items() if node != '/**' and name in section]
        default = '; '.join(values)
        tunable = ('' if d.read_only else " (settable until the node's first sample)"
                   if d.run_control else ' (tunable at runtime)')
        lines.append(f"| `{name}` | {', '.join(d.nodes)} | {default} | {d.allowed()} | "
                     f"{' '.join(d.description.split())}{tunable} |")
    return '\n'.join(lines)


def main() -> None:
    print(table())


if __name__ == '__main__':
    main()
