"""Parameter definitions, validation and ROS parameter files, without ROS.

``config/parameter_definitions.yaml`` declares every parameter once (type, unit, bounds, the
nodes that use it, whether it is tunable); ``config/scara_smc.yaml`` holds the values in ROS
parameter-file form. The nodes build their ParameterDescriptors from these definitions, and
the ROS-free simulator reads the same files, so both see the same values and the same checks.
"""
from __future__ import annotations

import difflib
import math
import re
import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterable, Mapping

import yaml

PACKAGE = 'scara_smc'
NODE_NAMES = ('plant', 'trajectory', 'controller')
DEFAULT_PARAMETER_FILE = 'scara_smc.yaml'
DEFINITIONS_FILE = 'parameter_definitions.yaml'

_SCALAR_TYPES = {'double': float, 'integer': int, 'bool': bool, 'string': str}
_ARRAY_TYPES = {'double_array': float, 'string_array': str, 'integer_array': int}


class ParameterError(ValueError):
    """A parameter value is not allowed; the message names the parameter and the rule."""


# Parameters every rclpy node has; a file may set them for any node.
ROS_PARAMETERS = ('use_sim_time', 'start_type_description_service')
ROS_PARAMETER_PREFIXES = ('qos_overrides.',)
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


class RclLoader(yaml.SafeLoader):
    """A YAML loader that types plain scalars as rcl does (see above)."""


RclLoader.yaml_implicit_resolvers = {}
RclLoader.add_implicit_resolver(_PLAIN, re.compile(r'.*', re.DOTALL), None)


def _rcl_scalar(loader: RclLoader, node: yaml.ScalarNode) -> Any:
    text = loader.construct_scalar(node)
    if text in _RCL_TRUE:
        return True
    if text in _RCL_FALSE:
        return False
    if _INTEGER.fullmatch(text):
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


def unknown_name(name: str, where: str) -> str:
    return f"unknown parameter '{name}'{where}{closest(name, definitions())}"


def unknown_section(section: str, where: str) -> str:
    return (f"section '{section}'{where} is not a node of scara_smc"
            f"{closest(section.strip('/'), SECTION_NODES)}")


@dataclass(frozen=True)
class ParameterDefinition:
    """One entry of parameter_definitions.yaml."""

    name: str
    type: str
    nodes: tuple[str, ...]
    description: str
    unit: str = ''
    length: int | None = None
    greater_than: float | None = None
    at_least: float | None = None
    at_most: float | None = None
    choices: tuple | None = None
    tunable: bool = False

    @property
    def element_type(self) -> type:
        return _SCALAR_TYPES.get(self.type) or _ARRAY_TYPES[self.type]

    @property
    def is_array(self) -> bool:
        return self.type in _ARRAY_TYPES

    def allowed(self) -> str:
        """The rule, in words: 'a double > 0 and <= 0.1 (s)'."""
        kind = (f'{self.length} values of type {self.element_type.__name__}' if self.is_array
                else f'a {self.type}')
        rules = []
        if self.choices is not None:
            rules.append('one of ' + ', '.join(str(c) for c in self.choices))
        if self.greater_than is not None:
            rules.append(f'> {self.greater_than:g}')
        if self.at_least is not None:
            rules.append(f'>= {self.at_least:g}')
        if self.at_most is not None:
            rules.append(f'<= {self.at_most:g}')
        separator = ', each ' if self.is_array else ', ' if self.choices is not None else ' '
        text = kind + (separator if rules else '')
        text += ' and '.join(rules)
        return text + (f' ({self.unit})' if self.unit else '')

    def check(self, value: Any) -> None:
        """Raise ParameterError unless ``value`` is allowed."""
        problem = self._problem(value)
        if problem:
            raise ParameterError(
                f"parameter '{self.name}' = {value!r}: {problem}; allowed: {self.allowed()}")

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
        if expected in (float, int):
            if expected is float and not math.isfinite(element):
                return 'not a finite number'
            if self.greater_than is not None and not element > self.greater_than:
                return f'{element} is not > {self.greater_than:g}'
            if self.at_least is not None and not element >= self.at_least:
                return f'{element} is below {self.at_least:g}'
            if self.at_most is not None and not element <= self.at_most:
                return f'{element} is above {self.at_most:g}'
        if self.choices is not None and element not in self.choices:
            return f'{element!r} is not a known choice'
        return None


def share_path(filename: str) -> Path:
    """Locate a file of the package's ``config/`` folder.

    Looks in the ament index (a colcon or apt install), then in ``<prefix>/share`` of the
    running Python (a pip install), then in the source checkout.
    """
    candidates = []
    try:
        from ament_index_python.packages import (  # noqa: PLC0415 (optional dependency)
            PackageNotFoundError, get_package_share_directory)
        try:
            candidates.append(Path(get_package_share_directory(PACKAGE)) / 'config')
        except (PackageNotFoundError, OSError):  # not installed, or no AMENT_PREFIX_PATH
            pass
    except ImportError:
        pass
    candidates.append(Path(sys.prefix) / 'share' / PACKAGE / 'config')
    candidates.append(Path(__file__).resolve().parent.parent / 'config')
    for folder in candidates:
        if (folder / filename).is_file():
            return folder / filename
    raise FileNotFoundError(f'{filename} not found in ' + ', '.join(map(str, candidates)))


@lru_cache(maxsize=None)
def definitions() -> dict[str, ParameterDefinition]:
    """All parameter definitions, by name."""
    raw = yaml.safe_load(share_path(DEFINITIONS_FILE).read_text())
    result = {}
    for name, entry in raw.items():
        entry = dict(entry)
        entry['nodes'] = tuple(entry['nodes'])
        if 'choices' in entry:
            entry['choices'] = tuple(entry['choices'])
        result[name] = ParameterDefinition(name=name, **entry)
    return result


def definitions_for(node: str) -> dict[str, ParameterDefinition]:
    """The parameters a node declares."""
    return {name: d for name, d in definitions().items() if node in d.nodes}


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
        text = Path(path).read_text()
    except IsADirectoryError:
        raise ParameterError(f'{path}: a folder, not a parameter file') from None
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
    sections = {}
    for section, body in raw.items():
        if not isinstance(body, Mapping) or 'ros__parameters' not in body:
            raise ParameterError(f"{path}: section '{section}' has no ros__parameters")
        if not isinstance(body['ros__parameters'], Mapping):
            raise ParameterError(f"{path}: section '{section}': ros__parameters is not a "
                                 'mapping of names to values')
        key = '/**' if section in ('/**', '**') else str(section).lstrip('/')
        sections[key] = flatten(body['ros__parameters'])
    return sections


def check_known(files: Iterable[str | Path] = (),
                overrides: Mapping[str, Any] | None = None) -> None:
    """ParameterError for the first section or name that no node of the graph knows, in the
    files (sections: /** or a node of the graph) and in ``[node:]name`` overrides."""
    for path in files:
        for section, values in read_parameter_file(path).items():
            if section != '/**' and section.rsplit('/', 1)[-1] not in SECTION_NODES:
                raise ParameterError(unknown_section(section, f' of {path}'))
            for name in values:
                if not is_known(name):
                    raise ParameterError(unknown_name(name, f" in section '{section}' of {path}"))
    for key in overrides or {}:
        node, _, name = key.rpartition(':')
        if node and node not in SECTION_NODES:
            raise ParameterError(f"--set {key}: node '{node}' is not a node of scara_smc"
                                 f'{closest(node, SECTION_NODES)}')
        if not is_known(name):
            raise ParameterError(unknown_name(name, f' (--set {key})'))


def node_values(node: str, files: Iterable[str | Path] = (),
                overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Resolve a node's parameters as ROS does: defaults, then each file, then overrides.

    Each file contributes its ``/**`` section and then the node's own section; the package's
    default file always comes first. ``overrides`` maps ``name`` (every node) or
    ``node:name`` (one node) to a value. Every value the node declares is checked.
    """
    check_known(files, overrides)
    values: dict[str, Any] = {}
    for path in (share_path(DEFAULT_PARAMETER_FILE), *files):
        sections = read_parameter_file(path)
        values.update(sections.get('/**', {}))
        values.update(sections.get(node, {}))
    for key, value in (overrides or {}).items():
        target, _, name = key.rpartition(':')
        if target in ('', node):
            values[name] = value
    declared = definitions_for(node)
    missing = sorted(set(declared) - set(values))
    if missing:
        raise ParameterError(f'{node}: no value for parameter(s) {", ".join(missing)}')
    result = {name: values[name] for name in declared}
    for name, definition in declared.items():
        definition.check(result[name])
    return result


def graph_values(files: Iterable[str | Path] = (),
                 overrides: Mapping[str, Any] | None = None) -> dict[str, dict[str, Any]]:
    """node_values() of every node of the experiment graph, by node name."""
    files = tuple(files)
    return {node: node_values(node, files, overrides) for node in NODE_NAMES}
