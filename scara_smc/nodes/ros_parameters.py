"""ROS parameters from the definitions: declaration with typed, ranged descriptors, the checks
on ``param set``, and the time mode's use_sim_time."""
from __future__ import annotations

import array
from typing import Any, Callable, Iterable

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from scara_smc.params import definitions, parameters
from scara_smc.params.definitions import ParameterDefinition
from scara_smc.params.errors import ParameterError

_ROS_TYPES = {
    'double': ParameterType.PARAMETER_DOUBLE, 'int': ParameterType.PARAMETER_INTEGER,
    'bool': ParameterType.PARAMETER_BOOL, 'string': ParameterType.PARAMETER_STRING,
    'double_array': ParameterType.PARAMETER_DOUBLE_ARRAY,
    'int_array': ParameterType.PARAMETER_INTEGER_ARRAY,
    'string_array': ParameterType.PARAMETER_STRING_ARRAY,
}


def _descriptor(definition: ParameterDefinition, dynamic: bool) -> ParameterDescriptor:
    # read_only in the definitions: fixed by a run, from configure to cleanup (the node's
    # state decides, ProcessNode._check_parameters_for_state), so never read-only for rcl
    descriptor = ParameterDescriptor(
        name=definition.name, description=' '.join(definition.description.split()),
        additional_constraints='allowed: ' + definition.allowed() + (
            '; set while unconfigured (fixed from configure to cleanup)'
            if definition.read_only else ''))
    if dynamic:
        descriptor.dynamic_typing = True
        return descriptor
    descriptor.type = _ROS_TYPES[definition.type]
    bounds = definition.range()
    if bounds is not None and definition.type == 'double':
        descriptor.floating_point_range = [
            FloatingPointRange(from_value=float(bounds[0]), to_value=float(bounds[1]))]
    elif bounds is not None and definition.type == 'int':
        descriptor.integer_range = [
            IntegerRange(from_value=int(bounds[0]), to_value=int(bounds[1]), step=1)]
    return descriptor


def plain(value: Any) -> Any:
    """Parameter value with arrays as lists (rclpy may hand out array.array)."""
    return list(value) if isinstance(value, (array.array, tuple)) else value


def declare_node_parameters(node: Node, kind: str) -> dict[str, Any]:
    """Declare the parameters of node ``kind`` from the definitions and return their values.

    Defaults: definitions.default_values (the definitions' default_value and node_defaults);
    --params-file and -p overrides apply on top, as usual in ROS. Every value is checked
    against its definition before it is used (ParameterError names the first bad one); then
    each parameter gets its typed, ranged, descriptor.
    """
    defaults = definitions.default_values(kind)
    declared = definitions.definitions_for(kind)
    for name, definition in declared.items():
        if name not in defaults:
            raise ParameterError(f"parameter '{name}': no default_value in its definition "
                                 '(give one, or a value in a parameter file)')
        node.declare_parameter(name, defaults[name], _descriptor(definition, dynamic=True))
    values = node_parameter_values(node, kind)
    for name, definition in declared.items():
        node.set_descriptor(name, _descriptor(definition, dynamic=False))
    return values


def node_parameter_values(node: Node, kind: str) -> dict[str, Any]:
    """The current values of the declared parameters of node ``kind``, checked
    (parameters.check_values: ParameterError names the first bad one)."""
    values = {name: plain(node.get_parameter(name).value)
              for name in definitions.definitions_for(kind)}
    parameters.check_values(kind, values)
    return values


def check_parameter_changes(kind: str, current: dict[str, Any],
                            changes: Iterable[Parameter]) -> SetParametersResult:
    """on-set-parameters check: the ``current`` values with the changes, as at start
    (parameters.check_values: definitions, then rules)."""
    declared = definitions.definitions_for(kind)
    changed = {c.name: plain(c.value) for c in changes if c.name in declared}
    try:
        parameters.check_values(kind, {**current, **changed})
    except ParameterError as error:
        return SetParametersResult(successful=False, reason=str(error))
    return SetParametersResult(successful=True)


# run control that a node takes until its first sample (experiment sets them on a node
# started elsewhere); after it they would mean nothing and are refused
START_PARAMETERS = ('autostart', 'required_subscriber')


def watch_start_parameters(node: Node, kind: str, values: dict[str, Any],
                           started: Callable[[], bool],
                           apply: Callable[[dict[str, Any]], None]) -> None:
    """Let ``node`` take START_PARAMETERS through its parameter service while ``started()``
    is false: checked as at start, then handed to ``apply`` (name: new value)."""
    current = dict(values)

    def check(changes: list[Parameter]) -> SetParametersResult:
        names = sorted({c.name for c in changes} & set(START_PARAMETERS))
        if not names:
            return SetParametersResult(successful=True)
        if started():
            return SetParametersResult(successful=False, reason=(
                f"{', '.join(names)}: taken only until the node's first sample, and "
                f'{node.get_fully_qualified_name()} has started'))
        return check_parameter_changes(kind, current,
                                       [c for c in changes if c.name in START_PARAMETERS])

    def after(changes: list[Parameter]) -> None:
        changed = {c.name: plain(c.value) for c in changes if c.name in START_PARAMETERS}
        if changed:
            current.update(changed)
            node.get_logger().info('before the start: ' + ', '.join(
                f'{name} = {value!r}' for name, value in changed.items()))
            apply(changed)

    node.add_on_set_parameters_callback(check)
    node.add_post_set_parameters_callback(after)


def apply_time_mode(node: Node, time_mode: str) -> None:
    """lock_step runs every node on simulated time from /clock; real_time on the wall clock.

    ``use_sim_time`` follows time_mode and cannot be changed; one given on the command line
    or in a file that says otherwise is not applied (the process says so when it starts:
    command_line.command_line_warnings)."""
    sim_time = time_mode == 'lock_step'
    node.set_parameters([Parameter('use_sim_time', value=sim_time)])

    def refuse(changes):
        if any(change.name == 'use_sim_time' for change in changes):
            return SetParametersResult(successful=False, reason=(
                f'use_sim_time follows time_mode ({time_mode}) and cannot be changed'))
        return SetParametersResult(successful=True)
    node.add_on_set_parameters_callback(refuse)
