"""Rules that tie several parameters together, each a small function of the values that
returns what is wrong (None when they are fine).

A definition (config/parameter_definitions.yaml) checks one parameter alone; these are the
rest. Each Rule names the parameter its message is about (the one to change) and every
parameter it reads; a node checks the rules whose parameters it declares, at start and on
every ``param set`` (parameters.check_values). Where a rule is the core's own condition,
the function asks the core, so that the condition is written once.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping

from scara_smc.core.arm import ArmParameters
from scara_smc.core.description import link_inertias
from scara_smc.core.trajectory import (
    ZERO_LENGTH,
    line_reach_problem,
    point_reach_problem,
    whole_periods,
)

Values = Mapping[str, Any]

ARM = ('arm.p1', 'arm.p2', 'arm.p3', 'arm.link1_length', 'arm.link2_length')
LINKS = ('arm.link1_length', 'arm.link2_length')
DURATIONS = ('path.ramp_up_duration', 'path.cruise_duration', 'path.ramp_down_duration',
             'path.hold_duration')
# |sin q2| below which a configuration counts as singular (det J = L1 L2 sin q2).
SINGULARITY_TOLERANCE = 1e-6
# share of the period the plant may poll before a deadline: the rest is left for the
# commands to arrive and for the other processes of the loop
MAX_SPIN_SHARE_OF_PERIOD = 0.5


@dataclass(frozen=True)
class Rule:
    """parameter: the one the message names; reads: every parameter ``check`` looks at;
    nodes: the nodes that check it (None: every node that declares ``reads``)."""

    parameter: str
    reads: tuple[str, ...]
    check: Callable[[Values], str | None]
    nodes: tuple[str, ...] | None = None


def _arm(values: Values) -> ArmParameters:
    return ArmParameters(*(values[name] for name in ARM))


def positive_definite_mass_matrix(values: Values) -> str | None:
    try:
        _arm(values)
    except ValueError as error:
        return str(error)
    return None


def link_masses_exist(values: Values) -> str | None:
    """The URDF's masses and inertias (core.description) must come out positive."""
    try:
        link_inertias(_arm(values))
    except ValueError as error:
        return f'{error} (the robot_description cannot be written)'
    return None


def path_has_length(values: Values) -> str | None:
    if values['path.start'] == values['path.end']:
        return f"equals path.start; {ZERO_LENGTH}"
    return None


def _point_reachable(name: str) -> Callable[[Values], str | None]:
    def check(values: Values) -> str | None:
        link1, link2 = (values[n] for n in LINKS)
        problem = point_reach_problem(values[name], link1, link2,
                                      values['path.workspace_margin'])
        return problem and f"{problem} (margin: path.workspace_margin)"
    check.__name__ = f'{name.replace(".", "_")}_reachable'
    return check


def line_clear_of_the_base(values: Values) -> str | None:
    if values['path.start'] == values['path.end']:
        return None  # path_has_length says so
    link1, link2 = (values[n] for n in LINKS)
    problem = line_reach_problem(values['path.start'], values['path.end'], link1, link2,
                                 values['path.workspace_margin'])
    return problem and f"(from path.start = {list(values['path.start'])}): {problem}"


def duration_is_whole_periods(values: Values) -> str | None:
    duration = sum(values[name] for name in DURATIONS)
    if whole_periods(values['period'], duration) is None:
        return (f'the experiment duration {duration} s (sum of the path durations) must be a '
                'whole number of periods')
    return None


def _lookahead_reaches(name: str, why: str) -> Callable[[Values], str | None]:
    def check(values: Values) -> str | None:
        if values['lookahead_samples'] < values[name]:
            return f'must be at least {name} = {values[name]} ({why})'
        return None
    check.__name__ = f'lookahead_reaches_{name}'
    return check


def nominal_configuration_regular(values: Values) -> str | None:
    if abs(math.sin(values['nominal_configuration'][1])) < SINGULARITY_TOLERANCE:
        return 'singular (sin q2 = 0); the task-space inertia is unbounded there'
    return None


def spin_within_the_period(values: Values) -> str | None:
    limit = MAX_SPIN_SHARE_OF_PERIOD * values['period']
    if values['deadline_spin_margin'] > limit:
        return (f'longer than {MAX_SPIN_SHARE_OF_PERIOD:g} x period = {limit:g} s: the plant '
                'would poll most of every period and leave no time for the commands')
    return None


RULES = (
    Rule('arm.p1', ARM, positive_definite_mass_matrix),
    Rule('arm.p1', ARM, link_masses_exist, nodes=('plant',)),
    Rule('path.end', ('path.start', 'path.end'), path_has_length),
    Rule('path.start', ('path.start', *LINKS, 'path.workspace_margin'),
         _point_reachable('path.start')),
    Rule('path.end', ('path.end', *LINKS, 'path.workspace_margin'),
         _point_reachable('path.end')),
    Rule('path.end', ('path.start', 'path.end', *LINKS, 'path.workspace_margin'),
         line_clear_of_the_base),
    Rule('period', ('period', *DURATIONS), duration_is_whole_periods),
    Rule('lookahead_samples', ('lookahead_samples', 'clock_period_samples'),
         _lookahead_reaches('clock_period_samples', 'setpoints must reach the next clock')),
    Rule('lookahead_samples', ('lookahead_samples', 'setpoint_batch_samples'),
         _lookahead_reaches('setpoint_batch_samples', 'setpoints must reach the next batch')),
    Rule('nominal_configuration', ('nominal_configuration',), nominal_configuration_regular),
    Rule('deadline_spin_margin', ('deadline_spin_margin', 'period'), spin_within_the_period),
)
