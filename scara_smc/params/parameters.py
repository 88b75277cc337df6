"""Parameter definitions, validation and ROS parameter files, without ROS.

``config/parameter_definitions.yaml`` declares every parameter once (type, default, unit,
bounds, the nodes that use it, whether it is read-only); ``config/scara_smc.yaml`` is those
defaults in ROS parameter-file form, written from the definitions (tools.parameter_file). The
nodes build their defaults and ParameterDescriptors from the definitions, and the ROS-free
tools read the same ones, so both see the same values and the same checks.
"""
from __future__ import annotations

import difflib
import re
from pathlib import Path
from typing import Any, Iterable, Mapping

from scara_smc.install import (  # noqa: F401 (parameters.share_path)
    PACKAGE,
    package_yaml,
    share_path,
)
from scara_smc.params.definitions import NODE_NAMES, default_values, definitions, definitions_for
from scara_smc.params.errors import ParameterError, shown
from scara_smc.params.parameter_files import read_parameter_file

DEFAULT_PARAMETER_FILE = 'scara_smc.yaml'


# Parameters every rclpy node has; a file may set them for any node.
ROS_PARAMETERS = ('use_sim_time', 'start_type_description_service')
ROS_PARAMETER_PREFIXES = ('qos_overrides.',)
# Why a ROS parameter is refused where this package's tools take values (--set, and for
# qos_overrides a parameter file too): it would be accepted and never applied.
ROS_PARAMETER_REFUSALS = {
    'use_sim_time': 'use_sim_time follows time_mode (true in lock_step, false in real_time): '
                    'set time_mode',
    'qos_overrides.': "this package's publishers and subscriptions take no QoS overrides "
                      '(their QoS follows time_mode: docs/ros2.md, QoS)',
}


def ros_parameter_refusal(name: str, in_file: bool) -> str | None:
    """Why ``name``, a parameter every ROS node has, is refused (None: it is taken); in a
    parameter file use_sim_time is taken (the nodes say it is not applied), as launch files
    often set it."""
    if name.startswith('qos_overrides.'):
        return ROS_PARAMETER_REFUSALS['qos_overrides.']
    if name == 'use_sim_time' and not in_file:
        return ROS_PARAMETER_REFUSALS['use_sim_time']
    return None


# Node sections a parameter file of this package may have (besides /**).
SECTION_NODES = (*NODE_NAMES, 'recorder')


def closest(name: str, known: Iterable[str]) -> str:
    """' (closest: x)' for the nearest known name, or ''."""
    known = list(known)
    match = difflib.get_close_matches(name, known, n=1, cutoff=0.6)
    if not match:  # a typo in the last part of a dotted name
        tails = {k.rsplit('.', 1)[-1]: k for k in known}
        tail = difflib.get_close_matches(name.rsplit('.', 1)[-1], list(tails), n=1, cutoff=0.75)
        match = [tails[tail[0]]] if tail else []
    return f' (closest: {match[0]})' if match else ''


def is_known(name: str) -> bool:
    """A parameter of some node of this package, or one every ROS node has."""
    return (name in definitions() or name in ROS_PARAMETERS
            or name.startswith(ROS_PARAMETER_PREFIXES))


def unknown_name(name: str, where: str, node: str | None = None) -> str:
    """The message for a parameter ``name`` that ``node`` (or every node) does not declare:
    whose parameter it is if another node's, else the closest name the node has."""
    every = definitions()
    if node is not None and name in every:
        owners = ', '.join(every[name].nodes) or 'no node'
        return f"unknown parameter '{name}'{where}: it is a parameter of {owners}"
    own = definitions_for(node) if node is not None else every
    hint = closest(name, own) or closest(name, every)
    if not hint and node is not None:
        hint = f" (the {node}'s parameters: docs/parameters.md)"
    return f"unknown parameter '{name}'{where}{hint}"


def unknown_section(section: str, where: str) -> str:
    return (f"section '{section}'{where} is not a node of scara_smc"
            f"{closest(section.strip('/'), SECTION_NODES)}")


def section_names_node(section: str, node: str) -> bool:
    """Whether the parameter file section ``section`` applies to the node whose fully
    qualified name is ``node`` ('/arm1/controller'), as rcl matches them: a section without
    a leading '/' lies under the root ('controller' is '/controller'), '*' stands for one
    name and '**' for any number of names, none included ('/**' is every node,
    '/**/controller' every controller, '/arm1/**' every node under /arm1)."""
    pattern = ''
    for token in section.strip('/').split('/'):
        pattern += ('(?:/[^/]+)*' if token == '**' else '/[^/]+' if token == '*'
                    else '/' + re.escape(token))
    return re.fullmatch(pattern, node) is not None


class ParameterEntries:
    """The parameter entries rcl collects from ``--params-file`` sections and ``-p`` values,
    in the order of the arguments: one entry per section name, in the order each name first
    appears, a later value in the same section replacing an earlier one (``-p`` values go
    under ``/**``). rclpy then applies, in that order, every entry whose section names the
    node (section_names_node). The one resolver of the nodes (command_line.command_line_values)
    and of the tools (node_values)."""

    def __init__(self) -> None:
        self.sections: dict[str, dict[str, Any]] = {}
        self.where: dict[tuple[str, str], str] = {}  # (section, name): the file, or '-p'

    def add(self, section: str, body: Mapping[str, Any], where: str) -> None:
        self.sections.setdefault(section, {}).update(body)
        self.where.update({(section, name): where for name in body})

    def add_file(self, path: str | Path) -> dict[str, dict[str, Any]]:
        """Add every section of the parameter file ``path``; returns them."""
        sections = read_parameter_file(path)
        for section, body in sections.items():
            self.add(section, body, str(path))
        return sections

    def apply(self, full_name: str, values: dict[str, Any]) -> dict[str, tuple[str, str]]:
        """Update ``values`` with every entry that names the node ``full_name``
        ('/arm1/plant'), in rcl's order; for each name set, (section, where) of the value
        that won."""
        winner = {}
        for section, body in self.sections.items():
            if section_names_node(section, full_name):
                values.update(body)
                winner.update({name: (section, self.where[(section, name)]) for name in body})
        return winner


def check_known(files: Iterable[str | Path] = (),
                overrides: Mapping[str, Any] | None = None) -> None:
    """ParameterError for the first section or name that no node of the graph knows, in the
    files (sections: a node of the graph, or ending in a wildcard, '/**', '/arm1/*') and
    in ``[node:]name`` overrides."""
    for path in files:
        for section, values in read_parameter_file(path).items():
            if section.rsplit('/', 1)[-1] not in (*SECTION_NODES, '*', '**'):
                raise ParameterError(unknown_section(section, f' of {path}'))
            for name in values:
                if not is_known(name):
                    raise ParameterError(unknown_name(name, f" in section '{section}' of {path}"))
                if refusal := ros_parameter_refusal(name, in_file=True):
                    raise ParameterError(f"'{name}' in section '{section}' of {path}: {refusal}")
    for key in overrides or {}:
        node, _, name = key.rpartition(':')
        if node and node not in SECTION_NODES:
            raise ParameterError(f"--set {key}: node '{node}' is not a node of scara_smc"
                                 f'{closest(node, SECTION_NODES)}')
        if not is_known(name):
            raise ParameterError(unknown_name(name, f' (--set {key})'))
        if refusal := ros_parameter_refusal(name, in_file=False):
            raise ParameterError(f'--set {key}: {refusal}')
        if node and name not in definitions_for(node):
            owners = ', '.join(definitions()[name].nodes)
            raise ParameterError(f"--set {key}: {node} does not declare '{name}' (it belongs "
                                 f'to {owners}: --set {name}=... reaches every node that '
                                 'declares it)')


def check_values(node: str, values: Mapping[str, Any]) -> None:
    """ParameterError for the first value of ``node`` its definition refuses, then for the
    first rule of scara_smc.params.rules that the values break (the rules whose parameters the node
    declares). The one check of parameter values, for the nodes and the ROS-free tools."""
    declared = definitions_for(node)
    for name, value in values.items():
        if name in declared:
            declared[name].check(value)
    from scara_smc.params.rules import (
        RULES,  # noqa: PLC0415 (the rules use the core, this does not)
    )
    for rule in RULES:
        if (rule.nodes is None or node in rule.nodes) and all(n in values for n in rule.reads):
            problem = rule.check(values)
            if problem:
                raise ParameterError(
                    f"parameter '{rule.parameter}' = {shown(values[rule.parameter])}: {problem}")


def node_values(node: str, files: Iterable[str | Path] = (),
                overrides: Mapping[str, Any] | None = None,
                namespace: str = '') -> dict[str, Any]:
    """Resolve a node's parameters as ROS does: defaults, then each file, then overrides.

    The files' sections that name the node in ``namespace`` ('/arm1'; '' for the root) as
    rcl matches them ('/**', 'plant', '/**/plant', '/arm1/*') apply in rcl's order
    (ParameterEntries), after the package's defaults. ``overrides`` (``--set``) come last:
    they map ``name`` (every node) or ``node:name`` (one node) to a value. Every value the
    node declares is checked.
    """
    check_known(files, overrides)
    values = default_values(node)
    entries = ParameterEntries()
    for path in files:
        entries.add_file(path)
    entries.apply(f"{namespace.rstrip('/')}/{node}", values)
    for key, value in (overrides or {}).items():
        target, _, name = key.rpartition(':')
        if target in ('', node):
            values[name] = value
    declared = definitions_for(node)
    missing = sorted(set(declared) - set(values))
    if missing:
        raise ParameterError(f'{node}: no value for parameter(s) {", ".join(missing)}')
    result = {name: values[name] for name in declared}
    check_values(node, result)
    return result


def graph_values(files: Iterable[str | Path] = (),
                 overrides: Mapping[str, Any] | None = None,
                 namespace: str = '') -> dict[str, dict[str, Any]]:
    """node_values() of every node of the experiment graph in ``namespace``, by node
    name."""
    files = tuple(files)
    check_sections_apply(files, namespace)
    return {node: node_values(node, files, overrides, namespace) for node in NODE_NAMES}


def check_sections_apply(files: Iterable[str | Path], namespace: str = '') -> None:
    """ParameterError for a section of the files that names no node of the graph (nor its
    recorder) in ``namespace`` (a section of another namespace, '/arm2/plant' for a run at
    the root): its values would be read and never applied."""
    prefix = namespace.rstrip('/')
    names = [f'{prefix}/{node}' for node in SECTION_NODES]
    for path in files:
        for section in read_parameter_file(path):
            if not any(section_names_node(section, name) for name in names):
                raise ParameterError(
                    f"section '{section}' of {path} names no node of this run (its nodes: "
                    f"{', '.join(names)}): its values would not be applied"
                    + ('' if namespace else '; for a graph in a namespace: --namespace'))
