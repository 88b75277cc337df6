"""Print the parameter reference (markdown) from parameter_definitions.yaml and the defaults."""
from __future__ import annotations

from scara_smc import parameters


def table() -> str:
    """One markdown table row per parameter: name, nodes, type, default, unit, rule, meaning."""
    defaults = parameters.read_parameter_file(
        parameters.share_path(parameters.DEFAULT_PARAMETER_FILE))
    lines = ['| parameter | nodes | default | allowed | description |',
             '|---|---|---|---|---|']
    for name, d in parameters.definitions().items():
        default = next((section[name] for section in defaults.values() if name in section), '')
        tunable = ' (tunable at runtime)' if d.tunable else ''
        lines.append(f"| `{name}` | {', '.join(d.nodes)} | `{default}` | {d.allowed()} | "
                     f"{' '.join(d.description.split())}{tunable} |")
    return '\n'.join(lines)


def main() -> None:
    print(table())


if __name__ == '__main__':
    main()
