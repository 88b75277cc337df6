"""Parameter definitions, validation and ROS parameter files, without ROS.

``config/parameter_definitions.yaml`` declares every parameter once (type, default, unit,
bounds, the nodes that use it, whether it is read-only); ``config/scara_smc.yaml`` is those
defaults in ROS parameter-file form, written from the definitions (tools.parameter_file). The
nodes build their defaults and ParameterDescriptors from the definitions, and the ROS-free
tools read the same ones, so both see the same values and the same checks.
"""
from __future__ import annotations

import builtins
import copy
import dataclasses
import difflib
import math
import re
import stat
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import yaml

from scara_smc import registry
from scara_smc.install import (  # noqa: F401 (parameters.share_path)
    PACKAGE,
    package_yaml,
    share_path,
)

# the graph's nodes (scara_smc.registry: the package's and the registered ones)
NODE_NAMES = registry.node_names()
DEFAULT_PARAMETER_FILE = 'scara_smc.yaml'
DEFINITIONS_FILE = 'parameter_definitions.yaml'

_SCALAR_TYPES = {'double': float, 'int': int, 'bool': bool, 'string': str}
_ARRAY_TYPES = {'double_array': float, 'string_array': str, 'int_array': int}


# the longest message a ParameterError keeps (a 5 MB value would otherwise be its message)
MAX_MESSAGE_CHARS = 600


def shown(value: Any, limit: int = 80) -> str:
    """repr(value) for a message, cut to ``limit`` characters."""
    text = repr(value)
    return text if len(text) <= limit else f'{text[:limit]}... ({len(text)} characters)'


class ParameterError(ValueError):
    """A parameter value is not allowed; the message names the parameter and the rule (cut
    to MAX_MESSAGE_CHARS: one line, whatever the value)."""

    def __init__(self, message: str) -> None:
        message = ' '.join(str(message).split('\n'))
        if len(message) > MAX_MESSAGE_CHARS:
            message = message[:MAX_MESSAGE_CHARS] + f'... ({len(message)} characters)'
        super().__init__(message)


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

# --- YAML as rcl reads it --------------------------------------------------------------------
# rcl_yaml_param_parser types a plain (unquoted) scalar itself: one of these words is a bool,
# then what strtol reads whole is an integer, then what strtod reads whole is a double, else
# a string; a quoted scalar is always a string. PyYAML's YAML 1.1 rules differ (1e-3 and
# 1.0e308 are strings there, 'yes' a bool in both).
_RCL_TRUE = ('Y', 'y', 'yes', 'Yes', 'YES', 'true', 'True', 'TRUE', 'on', 'On', 'ON')
_RCL_FALSE = ('N', 'n', 'no', 'No', 'NO', 'false', 'False', 'FALSE', 'off', 'Off', 'OFF')
_INTEGER = re.compile(r'[-+]?[0-9]+')
_DOUBLE = re.compile(r'[-+]?(([0-9]+\.?[0-9]*|\.[0-9]+)([eE][-+]?[0-9]+)?|inf|infinity|nan)',
                     re.IGNORECASE)
_PLAIN = 'tag:scara_smc,2026:rcl-plain'


# Bounds of what a parameter file may be, checked before and while it is parsed: a 1 MiB
# file is about 30000 parameters; deeper nesting than this is no parameter file; aliases are
# refused (an alias bomb of a few hundred bytes expands to gigabytes).
MAX_PARAMETER_FILE_BYTES = 1 << 20
MAX_YAML_DEPTH = 32
# rcl stores integers as int64
INT64 = (-(1 << 63), (1 << 63) - 1)


class RclLoader(yaml.SafeLoader):
    """A YAML loader that types plain scalars as rcl does (see above), with no aliases and
    at most MAX_YAML_DEPTH levels of nesting."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.composer.ComposerError(None, None, 'YAML aliases (*name) are not '
                                              'taken in parameter files', event.start_mark)
        self._depth = getattr(self, '_depth', 0) + 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise yaml.composer.ComposerError(
                    None, None, f'nested deeper than {MAX_YAML_DEPTH} levels',
                    self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):
        """A key given twice in one mapping: two mappings are merged, the later values
        winning, as rcl adds a repeated node section's (or namespace's) parameters to the
        same node; a value given twice is refused, naming the key and both lines (rcl would
        keep the later one silently: almost always a value edited in one place and not the
        other)."""
        mapping: dict = {}
        lines: dict = {}
        for key_node, value_node in node.value:
            key = self.construct_object(key_node, deep=True)
            if isinstance(key, (list, dict)):
                raise yaml.constructor.ConstructorError(
                    None, None, 'a list or a mapping as a key', key_node.start_mark)
            value = self.construct_object(value_node, deep=True)
            if key in mapping and not (isinstance(mapping[key], dict)
                                       and isinstance(value, dict)):
                raise yaml.constructor.ConstructorError(
                    None, None, f"'{key}' is given twice in one mapping (lines {lines[key]} and "
                    f'{key_node.start_mark.line + 1}): keep one', key_node.start_mark)
            if key in mapping:
                value = _merged(mapping[key], value)
            mapping[key] = value
            lines[key] = key_node.start_mark.line + 1
        return mapping


def _merged(first: dict, later: dict) -> dict:
    """``first`` updated by ``later``, nested mappings merged the same way."""
    merged = dict(first)
    for key, value in later.items():
        merged[key] = (_merged(merged[key], value) if isinstance(merged.get(key), dict)
                       and isinstance(value, dict) else value)
    return merged


RclLoader.yaml_implicit_resolvers = {}
RclLoader.add_implicit_resolver(_PLAIN, re.compile(r'.*', re.DOTALL), None)


def _rcl_scalar(loader: RclLoader, node: yaml.ScalarNode) -> Any:
    text = loader.construct_scalar(node)
    if text in _RCL_TRUE:
        return True
    if text in _RCL_FALSE:
        return False
    if _INTEGER.fullmatch(text):
        if len(text) > 20 or not INT64[0] <= int(text) <= INT64[1]:
            raise yaml.constructor.ConstructorError(
                None, None, f'integer {text[:30]}{"..." if len(text) > 30 else ""} is beyond '
                '64 bits', node.start_mark)
        return int(text)
    if _DOUBLE.fullmatch(text):
        return float(text)
    return text


RclLoader.add_constructor(_PLAIN, _rcl_scalar)


def load_yaml(text: str, what: str) -> Any:
    """``text`` read as rcl reads YAML; ParameterError in one line naming ``what``."""
    try:
        return yaml.load(text, Loader=RclLoader)  # noqa: S506 (a SafeLoader)
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark
        where = f' (line {mark.line + 1}, column {mark.column + 1})' if mark else ''
        raise ParameterError(f'{what}: not valid YAML: {error.problem or error}{where}') from None
    except yaml.YAMLError as error:
        raise ParameterError(f'{what}: not valid YAML: {" ".join(str(error).split())}') from None
    except RecursionError:
        raise ParameterError(f'{what}: a recursive YAML alias') from None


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


def _number(value) -> str:
    return f'{value:g}' if isinstance(value, float) else str(value)


# Each validator: (value, *arguments) -> what is wrong, or None; and the rule in words.
_SCALAR_VALIDATORS: dict[str, tuple[Callable[..., str | None], Callable[..., str]]] = {
    'gt<>': (lambda v, x: None if v > x else f'{v} is not > {_number(x)}',
             lambda x: f'> {_number(x)}'),
    'gt_eq<>': (lambda v, x: None if v >= x else f'{v} is below {_number(x)}',
                lambda x: f'>= {_number(x)}'),
    'lt<>': (lambda v, x: None if v < x else f'{v} is not < {_number(x)}',
             lambda x: f'< {_number(x)}'),
    'lt_eq<>': (lambda v, x: None if v <= x else f'{v} is above {_number(x)}',
                lambda x: f'<= {_number(x)}'),
    'bounds<>': (lambda v, lo, hi: None if lo <= v <= hi else
                 f'{v} is {"below " + _number(lo) if v < lo else "above " + _number(hi)}',
                 lambda lo, hi: f'>= {_number(lo)} and <= {_number(hi)}'),
    'one_of<>': (lambda v, choices: None if v in choices else f'{shown(v)} is not a known choice',
                 lambda choices: 'one of ' + ', '.join(str(c) for c in choices)),
}
# array validators apply a scalar one to every element (or look at the length)
_ELEMENT_VALIDATORS = {'element_bounds<>': 'bounds<>', 'lower_element_bounds<>': 'gt_eq<>',
                       'upper_element_bounds<>': 'lt_eq<>', 'scara_smc::element_gt': 'gt<>'}


@dataclass(frozen=True)
class ParameterDefinition:
    """One parameter of parameter_definitions.yaml.

    validation: (validator, arguments) pairs in generate_parameter_library's names.
    read_only: false for the parameters that may change while a node runs.
    run_control: how a run is driven, watched and scheduled on its host (autostart,
    scheduling.*), not what the experiment is: not compared on nodes started elsewhere.
    default_value: the value when no parameter file gives one (None only for a law of
    another package that gives none: a value must then come from a file).
    node_defaults: node -> its default instead of ``default_value`` (e.g. the trajectory's
    lower scheduling.priority).
    """

    name: str
    type: str
    nodes: tuple[str, ...]
    description: str
    unit: str = ''
    read_only: bool = False
    run_control: bool = False
    validation: tuple[tuple[str, tuple], ...] = ()
    default_value: Any = None
    node_defaults: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        known = {*_SCALAR_VALIDATORS, *_ELEMENT_VALIDATORS, 'fixed_size<>'}
        for validator, _ in self.validation:
            if validator not in known:
                raise ValueError(f'{DEFINITIONS_FILE}: {self.name}: unknown validator '
                                 f'{validator!r}')
        for node in self.node_defaults:
            if node not in self.nodes:
                raise ValueError(f'{DEFINITIONS_FILE}: {self.name}: node_defaults names '
                                 f"{node}, which does not declare it ({', '.join(self.nodes)})")
        for default in (self.default_value, *self.node_defaults.values()):
            if default is not None and (problem := self._problem(default)):
                raise ValueError(f'{DEFINITIONS_FILE}: {self.name}: default {shown(default)}: '
                                 f'{problem}')

    def default_for(self, node: str) -> Any:
        """The default of ``node``: its node_defaults entry, else default_value."""
        return self.node_defaults.get(node, self.default_value)

    @property
    def element_type(self) -> builtins.type:
        return _SCALAR_TYPES.get(self.type) or _ARRAY_TYPES[self.type]

    @property
    def is_array(self) -> bool:
        return self.type in _ARRAY_TYPES

    def argument(self, validator: str):
        """The arguments of ``validator`` if the definition has it, else None."""
        return next((args for name, args in self.validation if name == validator), None)

    @property
    def length(self) -> int | None:
        """fixed_size<> of an array, or None."""
        size = self.argument('fixed_size<>')
        return None if size is None else size[0]

    @property
    def choices(self) -> tuple | None:
        """one_of<> of a parameter, or None."""
        choices = self.argument('one_of<>')
        return None if choices is None else tuple(choices[0])

    def range(self) -> tuple[float, float] | None:
        """(low, high) when the value (scalars only) is bounded on both sides, for the
        descriptor's floating_point_range or integer_range."""
        if self.is_array:
            return None
        bounds = self.argument('bounds<>')
        if bounds is not None:
            return bounds[0], bounds[1]
        low = self.argument('gt_eq<>') or self.argument('gt<>')
        high = self.argument('lt_eq<>')
        return (low[0], high[0]) if low is not None and high is not None else None

    def _element_rules(self):
        """(scalar validator, arguments) applying to the value or to each element."""
        for validator, args in self.validation:
            if validator == 'fixed_size<>':
                continue
            yield _ELEMENT_VALIDATORS.get(validator, validator), args

    def allowed(self) -> str:
        """The rule, in words: 'a double > 0 and <= 0.1 (s)'."""
        kind = (f'{self.length} values of type {self.element_type.__name__}'
                if self.is_array and self.length else
                f'values of type {self.element_type.__name__}' if self.is_array
                else 'an integer' if self.type == 'int' else f'a {self.type}')
        rules = [_SCALAR_VALIDATORS[v][1](*args) for v, args in self._element_rules()]
        separator = (', each ' if self.is_array else
                     ', ' if self.choices is not None else ' ')
        text = kind + (separator + ' and '.join(rules) if rules else '')
        return text + (f' ({self.unit})' if self.unit else '')

    def check(self, value: Any) -> None:
        """Raise ParameterError unless ``value`` is allowed."""
        problem = self._problem(value)
        if problem:
            raise ParameterError(
                f"parameter '{self.name}' = {shown(value)}: {problem}; allowed: {self.allowed()}")

    def _problem(self, value: Any) -> str | None:
        if self.is_array:
            if not isinstance(value, (list, tuple)):
                return f'expected a list, got {type(value).__name__}'
            if self.length is not None and len(value) != self.length:
                return f'expected {self.length} values, got {len(value)}'
            elements = value
        else:
            elements = [value]
        for element in elements:
            problem = self._element_problem(element)
            if problem:
                return problem
        return None

    def _element_problem(self, element: Any) -> str | None:
        expected = self.element_type
        if isinstance(element, bool) and expected is not bool:
            return f'expected {expected.__name__}, got bool'
        if not isinstance(element, expected):
            return f'expected {expected.__name__}, got {type(element).__name__}'
        if isinstance(element, float) and not math.isfinite(element):  # (expected float)
            return 'not a finite number'
        for validator, args in self._element_rules():
            problem = _SCALAR_VALIDATORS[validator][0](element, *args)
            if problem:
                return problem
        return None


@lru_cache(maxsize=None)
def definitions() -> dict[str, ParameterDefinition]:
    """All parameter definitions, by dotted name (a mapping with a ``type`` is one; any other
    mapping is a group of them, as in generate_parameter_library): those of
    parameter_definitions.yaml, then each law's gains as ``<law>.<field>`` on the controller
    (declared by the law's Gains, scara_smc.core.laws.gains); control_law's choices are the
    laws found."""
    from scara_smc.core.laws import laws  # noqa: PLC0415 (the laws use the core, this does not)
    from scara_smc.core.laws.gains import gain_definitions  # noqa: PLC0415
    raw = package_yaml(DEFINITIONS_FILE)
    found_laws = laws()
    found = dict(_definitions({k: v for k, v in raw.items() if k not in found_laws}, ''))
    for law_name, law in found_laws.items():
        declared = gain_definitions(law_name, law.Gains)
        values = _law_values(law_name, raw.get(law_name) or {}, declared)
        tree = {law_name: {name: {**entry, **values.get(name, {}), 'nodes': ['controller']}
                           for name, entry in declared.items()}}
        found.update(_definitions(tree, ''))
    law_choice = found['control_law']
    found['control_law'] = dataclasses.replace(
        law_choice, validation=(*law_choice.validation, ('one_of<>', (list(laws()),))))
    return found


def _law_values(law_name: str, section: Mapping[str, Any],
                declared: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """The values a law's section of the definitions gives its gains: only ``default_value``
    (the law declares everything else); ValueError naming a gain the law does not have."""
    for name, entry in section.items():
        if name not in declared:
            raise ValueError(f"{DEFINITIONS_FILE}: {law_name}.{name}: not a gain of the law "
                             f"(its gains: {', '.join(declared)})")
        if not isinstance(entry, Mapping) or set(entry) != {'default_value'}:
            raise ValueError(f'{DEFINITIONS_FILE}: {law_name}.{name}: give only default_value '
                             '(the law declares the rest, on its Gains fields)')
    return dict(section)


def _definitions(tree: Mapping[str, Any], prefix: str):
    for key, entry in tree.items():
        name = prefix + key
        if 'type' not in entry:
            yield from _definitions(entry, name + '.')
            continue
        entry = dict(entry)
        entry['nodes'] = tuple(node for group in entry['nodes'] for node in (
            NODE_NAMES if group == registry.GRAPH_GROUP else (group,)))
        entry['validation'] = tuple((validator, tuple(args or ()))
                                    for validator, args in entry.get('validation', {}).items())
        yield name, ParameterDefinition(name=name, **entry)


def definitions_for(node: str) -> dict[str, ParameterDefinition]:
    """The parameters a node declares."""
    return {name: d for name, d in definitions().items() if node in d.nodes}


def default_values(node: str) -> dict[str, Any]:
    """A node's values before any file of the user's: its definitions' defaults."""
    return {name: copy.deepcopy(default) for name, d in definitions_for(node).items()
            if (default := d.default_for(node)) is not None}


def flatten(tree: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """Nested parameter dicts to dotted names, as ROS reads a parameter file."""
    flat = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            flat.update(flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def read_parameter_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Values of a ROS parameter file, per section (``/**`` and node names), flattened.

    Read as rcl reads it (RclLoader); anything that is not a parameter file (missing, a
    folder, binary, broken YAML, not a mapping of sections) is a one-line ParameterError."""
    try:
        info = Path(path).stat()
    except OSError as error:
        raise ParameterError(f'{path}: {error.strerror}') from None
    if stat.S_ISDIR(info.st_mode):
        raise ParameterError(f'{path}: a folder, not a parameter file')
    if not stat.S_ISREG(info.st_mode):  # a FIFO would block, /dev/zero never end
        raise ParameterError(f'{path}: not a regular file')
    if info.st_size > MAX_PARAMETER_FILE_BYTES:
        raise ParameterError(f'{path}: {info.st_size} bytes; a parameter file may have at '
                             f'most {MAX_PARAMETER_FILE_BYTES}')
    return copy.deepcopy(_parameter_file(str(path), info.st_mtime_ns, info.st_size))


@lru_cache(maxsize=64)
def _parameter_file(path: str, mtime_ns: int, size: int) -> dict[str, dict[str, Any]]:
    """read_parameter_file's parse, once per version of a file (callers get copies)."""
    try:
        with open(path, 'rb') as stream:
            text = stream.read(MAX_PARAMETER_FILE_BYTES + 1).decode()
    except UnicodeDecodeError:
        raise ParameterError(f'{path}: not a text file') from None
    except OSError as error:
        raise ParameterError(f'{path}: {error.strerror}') from None
    raw = load_yaml(text, str(path))
    if raw is None:
        return {}
    if not isinstance(raw, Mapping):
        raise ParameterError(f'{path}: not a parameter file (the top level is a '
                             f'{type(raw).__name__}, not node sections)')
    sections: dict[str, dict[str, Any]] = {}
    for section, body in raw.items():
        if not isinstance(body, Mapping) or 'ros__parameters' not in body:
            raise ParameterError(f"{path}: section '{section}' has no ros__parameters")
        if not isinstance(body['ros__parameters'], Mapping):
            raise ParameterError(f"{path}: section '{section}': ros__parameters is not a "
                                 'mapping of names to values')
        key = '/**' if section in ('/**', '**') else str(section).lstrip('/')
        # two spellings of one section ('/**' and '**'): one section, as rcl reads them
        sections[key] = {**sections.get(key, {}), **flatten(body['ros__parameters'])}
    return sections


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
    node (section_names_node). The one resolver of the nodes (runtime.command_line_values)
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
