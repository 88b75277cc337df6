"""The package's executables and the nodes of its graph, listed once.

Each graph node is a NodeSpec: its name (the node's name, its parameter section and its
executable), its class (a ProcessNode, scara_smc.nodes.process_node), the package whose
executable starts it (``ros2 run PACKAGE NAME``) and the topics of it an experiment records
(``streams``: a function of the run's shape, scara_smc.nodes.streams.RunShape). Read by the
entry points and setup.py (the executables), the parameter reader (each node's section, the
``graph`` group of the definitions), the composed process, the experiment's plan, recording
and graph check, and the launch file. A node of another package is registered through the
entry point group ``scara_smc.nodes`` (name = module:SPEC, a NodeSpec); it declares the
parameters every graph node declares (``nodes: [graph]`` in parameter_definitions.yaml) and
those the definitions give its own name.

Standard library only, and only what an interpreter has loaded at start (collections,
functools, importlib): setup.py reads this file before the package is installed, and every
executable imports it before its signal handlers are in place (scara_smc.entry).
"""
from __future__ import annotations

import importlib
from collections import namedtuple
from functools import lru_cache

PACKAGE = 'scara_smc'
# the node that paces the run and starts it (~/start): the other nodes answer it
PLANT = 'plant'
# the definitions' name for every graph node (parameter_definitions.yaml: nodes: [graph])
GRAPH_GROUP = 'graph'
ENTRY_POINT_GROUP = 'scara_smc.nodes'


class NodeSpec(namedtuple('NodeSpec', 'name node_class streams package',
                          defaults=('', PACKAGE))):
    """One node of the graph (see the module docstring): ``name``, ``node_class`` and
    ``streams`` ('module:attribute', imported when used; the class's module has the
    executable's ``main``), ``package`` (default: this one). Immutable."""

    __slots__ = ()

    @property
    def module(self) -> str:
        return self.node_class.partition(':')[0]

    @property
    def target(self) -> str:
        """What the executable runs ('module:main')."""
        return f'{self.module}:main'

    def load(self) -> type:
        """The node's class."""
        return _attribute(self.node_class)

    def recorded_streams(self, shape: object) -> list:
        """The topics of this node an experiment records, for a run of ``shape``."""
        return list(_attribute(self.streams)(shape)) if self.streams else []


def _attribute(path: str):
    module, _, name = path.partition(':')
    return getattr(importlib.import_module(module), name)


BUILT_IN = (
    NodeSpec(PLANT, 'scara_smc.nodes.plant_node:PlantNode',
             'scara_smc.nodes.streams:plant_streams'),
    NodeSpec('trajectory', 'scara_smc.nodes.trajectory_node:TrajectoryNode',
             'scara_smc.nodes.streams:trajectory_streams'),
    NodeSpec('controller', 'scara_smc.nodes.controller_node:ControllerNode',
             'scara_smc.nodes.streams:controller_streams'),
)

# the executables that are not one graph node each: 'module:function'
TOOLS = {
    'composed': 'scara_smc.nodes.composed:main',
    'simulate': 'scara_smc.tools.simulate_cli:main',
    'experiment': 'scara_smc.experiment.cli:main',
    'report': 'scara_smc.tools.report:main',
    'recorder': 'scara_smc.tools.recorder:main',
    'compare': 'scara_smc.tools.compare:main',
    'sweep': 'scara_smc.tools.sweep_cli:main',
    'bag_recover': 'scara_smc.tools.bag_recover:main',
    'write_urdf': 'scara_smc.tools.write_urdf:main',
}


def package_targets() -> dict[str, str]:
    """This package's executables: name -> 'module:function' (one console script each)."""
    return {**{spec.name: spec.target for spec in BUILT_IN}, **TOOLS}


@lru_cache(maxsize=None)
def _entry_points() -> tuple:
    import importlib.metadata  # noqa: PLC0415 (the entry points only: not at the executables' start)
    return tuple(sorted(importlib.metadata.entry_points(group=ENTRY_POINT_GROUP),
                        key=lambda e: e.name))


@lru_cache(maxsize=None)
def node_names() -> tuple[str, ...]:
    """The graph's node names, in start order: this package's, then those registered by
    installed packages (their entry points' names: nothing of theirs is imported, so that
    their modules may use the package's). ValueError for a name taken twice."""
    names = [spec.name for spec in BUILT_IN]
    for entry in _entry_points():
        if entry.name in names or entry.name in TOOLS:
            raise ValueError(f"entry point '{entry.name} = {entry.value}' "
                             f'({ENTRY_POINT_GROUP}): the name {entry.name!r} is taken')
        names.append(entry.name)
    return tuple(names)


@lru_cache(maxsize=None)
def graph_nodes() -> tuple[NodeSpec, ...]:
    """Every node of the graph (node_names' order), the registered ones loaded: ValueError
    for an entry point that is not a NodeSpec of its own name."""
    found = {spec.name: spec for spec in BUILT_IN}
    for entry in _entry_points():
        spec = entry.load()
        if not isinstance(spec, NodeSpec) or spec.name != entry.name:
            raise ValueError(f"entry point '{entry.name} = {entry.value}' "
                             f'({ENTRY_POINT_GROUP}): not a scara_smc.registry.NodeSpec '
                             f'named {entry.name!r}')
        found[spec.name] = spec
    return tuple(found[name] for name in node_names())


def node(name: str) -> NodeSpec:
    """The NodeSpec of ``name``; KeyError if there is none."""
    for spec in BUILT_IN:  # (the package's own without loading the registered ones)
        if spec.name == name:
            return spec
    for spec in graph_nodes():
        if spec.name == name:
            return spec
    raise KeyError(name)
