"""A law's gains declare their own parameters.

Each field of a law's ``Gains`` dataclass is made with ``per_axis_gain`` or ``scalar_gain``:
the field carries its parameter definition (type, unit, bounds, description) in the form of
``config/parameter_definitions.yaml``, as generate_parameter_library's entries, and the
parameter is ``<law>.<field>`` on the controller. A law shipped outside this package also
gives each gain its ``default`` (the entry's ``default_value``); the package's own laws take
theirs from their section at the end of ``config/parameter_definitions.yaml`` (the paper's
values).
"""
from __future__ import annotations

import dataclasses
from typing import Any

PARAMETER = 'parameter'  # the metadata key of a gain's definition


def per_axis_gain(description: str, unit: str = '', upper: float = 1e5,
                  default: tuple[float, float] | None = None) -> Any:
    """A field of two values, one per Cartesian axis, each > 0 and <= ``upper``."""
    definition: dict[str, Any] = {
        'type': 'double_array', 'unit': unit, 'description': description,
        'validation': {'fixed_size<>': [2], 'scara_smc::element_gt': [0.0],
                       'upper_element_bounds<>': [upper]}}
    if default is not None:
        definition['default_value'] = [float(v) for v in default]
    return dataclasses.field(metadata={PARAMETER: definition})


def scalar_gain(description: str, unit: str = '', upper: float = 1e5,
                default: float | None = None) -> Any:
    """A field of one value > 0 and <= ``upper``."""
    definition: dict[str, Any] = {
        'type': 'double', 'unit': unit, 'description': description,
        'validation': {'gt<>': [0.0], 'lt_eq<>': [upper]}}
    if default is not None:
        definition['default_value'] = float(default)
    return dataclasses.field(metadata={PARAMETER: definition})


def gain_definitions(law_name: str, gains_type: type) -> dict[str, dict[str, Any]]:
    """{field: definition} of a law's Gains; ValueError naming a field made without one."""
    found = {}
    for field in dataclasses.fields(gains_type):
        definition = field.metadata.get(PARAMETER)
        if definition is None:
            raise ValueError(f"law '{law_name}': Gains field '{field.name}' has no parameter "
                             'definition (make it with per_axis_gain or scalar_gain)')
        found[field.name] = dict(definition)
    return found


def force_limit_gain() -> Any:
    """The saturation of F that every law of this package applies, N."""
    return per_axis_gain('Saturation of each axis of F (the sat[.] of eq. 17).', 'N')


def sliding_slope_gain(upper: float = 1e5) -> Any:
    """G1 = diag(c11, c22) of the sliding surface sigma = G1 e + e' (eqs. 53-54), 1/s."""
    return per_axis_gain("c11, c22 of the sliding surface sigma = G1 e + e' (eqs. 53-54).",
                         '1/s', upper)
