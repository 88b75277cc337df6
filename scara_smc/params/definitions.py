"""The parameter definitions (config/parameter_definitions.yaml, in generate_parameter_library's
terms, plus each law's gains declared by its Gains): each parameter's type, default, unit,
bounds and nodes, and the check of one value against its definition."""
from __future__ import annotations

import builtins
import copy
import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Callable, Mapping

from scara_smc import registry
from scara_smc.install import package_yaml
from scara_smc.params.errors import ParameterError, shown

# the graph's nodes (scara_smc.registry: the package's and the registered ones)
NODE_NAMES = registry.node_names()
DEFINITIONS_FILE = 'parameter_definitions.yaml'

_SCALAR_TYPES = {'double': float, 'int': int, 'bool': bool, 'string': str}
_ARRAY_TYPES = {'double_array': float, 'string_array': str, 'int_array': int}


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
