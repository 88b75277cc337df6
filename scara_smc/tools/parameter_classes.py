"""Write scara_smc/params/node_parameters.py: a frozen dataclass per node of the package (and per
group of its parameters) from config/parameter_definitions.yaml, so that code reads
``params.arm.p1`` (checked by mypy) instead of ``values['arm.p1']`` (found at run time).

The laws' gains are not in it: each law reads its own through its Gains (build.controller).

Run after editing the definitions: ``python -m scara_smc.tools.parameter_classes``;
test_lint fails while the module is stale.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from scara_smc import registry
from scara_smc.core.laws import laws
from scara_smc.params import definitions, parameters

TARGET = Path(__file__).resolve().parent.parent / 'params' / 'node_parameters.py'
PYTHON_TYPES = {'double': 'float', 'int': 'int', 'bool': 'bool', 'string': 'str',
                'double_array': 'tuple[float, ...]', 'string_array': 'tuple[str, ...]',
                'int_array': 'tuple[int, ...]'}


def _camel(parts) -> str:
    return ''.join(part.title().replace('_', '') for part in parts)


def _tree(node: str) -> dict:
    """The node's definitions of parameter_definitions.yaml as nested groups: {part: {...} or
    ParameterDefinition}. ``graph``: those every node of the graph declares (what a node
    added to scara_smc.registry gets: GraphNodeParameters)."""
    tree: dict = {}
    law_names = set(laws())  # a law's gains are read through the law's own Gains
    for name, definition in definitions.definitions().items():
        declared = (set(definitions.NODE_NAMES) <= set(definition.nodes)
                    if node == registry.GRAPH_GROUP else node in definition.nodes)
        if not declared or name.split('.')[0] in law_names:
            continue
        *groups, leaf = name.split('.')
        branch = tree
        for group in groups:
            branch = branch.setdefault(group, {})
        branch[leaf] = definition
    return tree


def _names(tree: dict) -> tuple:
    """The shape of a group: its parameters' names, its groups' shapes."""
    return tuple((key, _names(entry) if isinstance(entry, dict) else entry.name)
                 for key, entry in tree.items())


class _Module:
    """The classes written so far: a group of the same parameters in every node that has
    it (arm.*, path.*) is one class named after the group (Arm); a group whose parameters
    differ between nodes is one class per node (PlantScheduling)."""

    def __init__(self) -> None:
        self.trees = {node: _tree(node) for node in parameters.SECTION_NODES}
        self.graph_tree = _tree(registry.GRAPH_GROUP)  # not a node: no shape of its own
        self.lines: list[str] = []
        self.written: set[str] = set()

    def _shapes(self, group: tuple[str, ...]) -> dict[tuple, list[str]]:
        """The shapes of ``group`` in the nodes that have it: shape -> nodes."""
        shapes: dict[tuple, list[str]] = {}
        for node, tree in self.trees.items():
            branch: Any = tree
            for part in group:
                branch = branch.get(part) if isinstance(branch, dict) else None
            if isinstance(branch, dict):
                shapes.setdefault(_names(branch), []).append(node)
        return shapes

    def shared(self, node: str, group: tuple[str, ...]) -> bool:
        """Whether ``node``'s ``group`` has the shape most nodes give it (the fullest, among
        equals): that class is named after the group alone."""
        shapes = self._shapes(group)
        main = max(shapes, key=lambda shape: (len(shapes[shape]), len(shape)))
        branch: Any = self.trees.get(node, self.graph_tree)
        for part in group:
            branch = branch[part]
        return _names(branch) == main

    def class_name(self, node: str, group: tuple[str, ...]) -> str:
        if not group:
            return node.title() + 'NodeParameters'
        return _camel(group if self.shared(node, group) else (node, *group)) + 'Values'

    def write(self, node: str, group: tuple[str, ...], tree: dict) -> str:
        """The class of ``group`` of ``node`` (written before the classes that use it)."""
        name = self.class_name(node, group)
        if name in self.written:
            return name
        fields, builds = [], []
        for key, entry in tree.items():
            if isinstance(entry, dict):
                member = self.write(node, (*group, key), entry)
                fields.append(f'    {key}: {member}')
                builds.append(f'{key}={member}.from_values(values)')
                continue
            text = ' '.join(entry.description.split()) + (f' [{entry.unit}]' if entry.unit
                                                          else '')
            fields += [f'    # {text[:90]}' + ('...' if len(text) > 90 else ''),
                       f'    {key}: {PYTHON_TYPES[entry.type]}']
            value = f"values['{entry.name}']"
            builds.append(f'{key}=tuple({value})' if entry.is_array else f'{key}={value}')
        owners = self._shapes(group).get(_names(tree), [node]) if group else [node]
        if node == registry.GRAPH_GROUP:
            owners = ['every node of the graph (scara_smc.registry)']
        what = f"the {'.'.join(group)}.* parameters" if group else 'the parameters'
        self.lines += [
            '', '', '@dataclass(frozen=True)', f'class {name}:',
            f'    """{what.capitalize()} of: {", ".join(owners)}."""', '',
            *fields, '', '    @classmethod',
            f'    def from_values(cls, values: Mapping[str, Any]) -> {name}:',
            '        """From resolved values by dotted name (parameters.node_values)."""',
            '        return cls(', *[f'            {build},' for build in builds], '        )']
        self.written.add(name)
        return name


def source() -> str:
    """The module's text."""
    lines = ['"""Typed parameters of each node, generated from config/parameter_definitions.yaml',
             'by scara_smc.tools.parameter_classes: do not edit; run',
             '``python -m scara_smc.tools.parameter_classes`` after changing the definitions."""',
             'from __future__ import annotations', '', 'from dataclasses import dataclass',
             'from typing import Any, Mapping']
    module = _Module()
    for node, tree in module.trees.items():
        module.write(node, (), tree)
    module.write(registry.GRAPH_GROUP, (), module.graph_tree)
    classes = [f"    '{node}': {module.class_name(node, ())}," for node in module.trees]
    module.lines += [
        '', '', '# the typed parameters of each node of the package',
        'NODE_CLASSES: dict[str, Any] = {', *classes, '}', '', '',
        'def typed(node: str, values: Mapping[str, Any]) -> Any:',
        '    """The typed parameters of ``node`` from its resolved values by dotted name',
        '    (GraphNodeParameters for a node registered by another package)."""',
        '    return NODE_CLASSES.get(node, GraphNodeParameters).from_values(values)']
    return '\n'.join(lines + module.lines) + '\n'


def main() -> None:
    from scara_smc.records.files import write_text_atomically
    write_text_atomically(TARGET, source())
    print(f'wrote {TARGET}')


if __name__ == '__main__':
    main()
