"""Core objects from parameter values (the dotted names of parameter_definitions.yaml).

The one place where parameter names meet the ROS-free core: the nodes and the simulator both
call these builders, so a value means the same thing everywhere. Every error is a
ParameterError that names the parameter.
"""
from __future__ import annotations

import math
from dataclasses import fields
from typing import Any, Mapping

from scara_smc.core.arm import (
    ArmParameters, UnreachableError, inverse_kinematics, nominal_task_inertia, with_tip_payload)
from scara_smc.core.control import (
    BoundaryLayerSmcGains, CartesianPd, CartesianPdGains, ChatteringFreeGains,
    ChatteringFreeSlidingMode, ComputedTorque, ComputedTorqueGains, SignSmcGains,
    SlidingModeControl)
from scara_smc.core.disturbance import DelayLine, TipDisturbance
from scara_smc.core.dynamics import ArmState, PlantParameters
from scara_smc.core.encoder import Encoder
from scara_smc.core.trajectory import StraightLinePath, check_reachable
from scara_smc.parameters import ParameterError

Values = Mapping[str, Any]

# |sin q2| below which a configuration counts as singular (det J = L1 L2 sin q2).
SINGULARITY_TOLERANCE = 1e-6


def _pair(values: Values, name: str) -> tuple[float, float]:
    return (values[name][0], values[name][1])


def _reraise(error: ValueError) -> ParameterError:
    return error if isinstance(error, ParameterError) else ParameterError(str(error))


def arm_parameters(values: Values) -> ArmParameters:
    """ArmParameters from ``arm.*``."""
    try:
        return ArmParameters(values['arm.p1'], values['arm.p2'], values['arm.p3'],
                             values['arm.link1_length'], values['arm.link2_length'])
    except ValueError as error:
        raise _reraise(error) from None


def path(values: Values) -> StraightLinePath:
    """The straight-line path from ``path.*``, checked against the workspace of ``arm.*``."""
    try:
        line = StraightLinePath(_pair(values, 'path.start'), _pair(values, 'path.end'),
                                values['path.ramp_up_duration'], values['path.cruise_duration'],
                                values['path.ramp_down_duration'], values['path.hold_duration'])
        check_reachable(line, values['arm.link1_length'], values['arm.link2_length'],
                        values['path.workspace_margin'])
    except ValueError as error:
        raise _reraise(error) from None
    sample_count(values['period'], line.duration)
    return line


def sample_count(period: float, duration: float) -> int:
    """Number of periods in the experiment; the run has sample_count + 1 samples (0..N)."""
    periods = duration / period
    count = round(periods)
    if count < 1 or abs(periods - count) > 1e-6 * max(1.0, periods):
        raise ParameterError(
            f"parameter 'period' = {period}: the experiment duration {duration} s "
            '(sum of the path durations) must be a whole number of periods')
    return count


def lookahead_samples(values: Values) -> int:
    """Setpoints published ahead of the clock; at least one clock period, else the controller
    would wait for a setpoint that comes only with a clock message that never comes."""
    lookahead, clock_every = values['lookahead_samples'], values['clock_period_samples']
    if lookahead < clock_every:
        raise ParameterError(
            f"parameter 'lookahead_samples' = {lookahead}: must be at least "
            f'clock_period_samples = {clock_every} (setpoints must reach the next clock)')
    return lookahead


def sample_time(k: int, period: float) -> float:
    """Time of sample k, s: k T."""
    return k * period


def encoder(values: Values) -> Encoder:
    """The joint encoders from ``encoder_counts_per_revolution``."""
    return Encoder(values['encoder_counts_per_revolution'])


def plant_parameters(values: Values) -> PlantParameters:
    """The physical plant: ``arm.*`` plus ``payload_mass`` at the tip, friction times
    ``friction_scale``, torque limits and sub-steps (the tip force is set per period)."""
    try:
        scale = values['friction_scale']
        friction = _pair(values, 'coulomb_friction')
        return PlantParameters(with_tip_payload(arm_parameters(values), values['payload_mass']),
                               (friction[0] * scale, friction[1] * scale),
                               _pair(values, 'torque_limits'), values['integration_substeps'])
    except ValueError as error:
        raise _reraise(error) from None


def tip_disturbance(values: Values) -> TipDisturbance:
    """The external tip force from ``tip_disturbance_*``."""
    try:
        return TipDisturbance(_pair(values, 'tip_disturbance_force'),
                              values['tip_disturbance_profile'], values['tip_disturbance_start'],
                              values['tip_disturbance_frequency'])
    except ValueError as error:
        raise _reraise(error) from None


def measurement_delay(values: Values) -> DelayLine:
    """The delay line of the joint measurements (``measurement_delay_samples``)."""
    return DelayLine(values['measurement_delay_samples'])


def initial_state(values: Values) -> ArmState:
    """The arm at rest at its initial pose (``initial_pose``)."""
    if values['initial_pose'] == 'joint_positions':
        q = _pair(values, 'initial_joint_positions')
    else:
        try:
            q = inverse_kinematics(arm_parameters(values), path(values).start,
                                   values['elbow_sign'])
        except UnreachableError as error:
            raise ParameterError(f"parameter 'path.start': {error}") from None
    return ArmState(q, (0.0, 0.0))


def law_gains(values: Values, law: str | None = None):
    """Gains of ``law`` (default: the selected ``control_law``) from ``<law>.*``."""
    law = law or values['control_law']
    if law not in LAWS:
        raise ParameterError(f"parameter 'control_law' = {law!r}: unknown; allowed: "
                             + ', '.join(LAWS))
    gains_type = LAWS[law][0]
    try:
        return gains_type(**{f.name: _gain(values[f'{law}.{f.name}'])
                             for f in fields(gains_type)})
    except ValueError as error:
        raise _reraise(error) from None


def _gain(value):
    return tuple(value) if isinstance(value, (list, tuple)) else value


def nominal_inertia(values: Values) -> tuple[float, float]:
    """Mn (eq. 57) at ``nominal_configuration`` for the nominal arm ``arm.*``, kg."""
    arm = arm_parameters(values)
    q = _pair(values, 'nominal_configuration')
    if abs(math.sin(q[1])) < SINGULARITY_TOLERANCE:
        raise ParameterError(
            f"parameter 'nominal_configuration' = {list(q)}: singular (sin q2 = 0); "
            'the task-space inertia is unbounded there')
    return nominal_task_inertia(arm, q)


def check_graph(values: Mapping[str, Values]) -> None:
    """Build everything each node builds at start from ``values`` (node -> values), so that
    the cross-parameter checks fail here, naming the parameter, before any node starts."""
    plant, trajectory, controller = values['plant'], values['trajectory'], values['controller']
    plant_parameters(plant)
    initial_state(plant)
    tip_disturbance(plant)
    measurement_delay(plant)
    path(plant)
    path(trajectory)
    lookahead_samples(trajectory)
    control_law(controller)


LAWS = {
    'chattering_free_smc': (
        ChatteringFreeGains,
        lambda arm, mn, g, period: ChatteringFreeSlidingMode(arm, mn, g, period)),
    'sign_smc': (SignSmcGains, lambda arm, mn, g, period: SlidingModeControl(arm, mn, g, period)),
    'boundary_layer_smc': (
        BoundaryLayerSmcGains, lambda arm, mn, g, period: SlidingModeControl(arm, mn, g, period)),
    'cartesian_pd': (CartesianPdGains, lambda arm, mn, g, period: CartesianPd(arm, g)),
    'computed_torque': (ComputedTorqueGains,
                        lambda arm, mn, g, period: ComputedTorque(arm, g, period)),
}


def control_law(values: Values):
    """The controller's law (``control_law``) with its gains from ``<law>.*``."""
    gains = law_gains(values)
    make = LAWS[values['control_law']][1]
    return make(arm_parameters(values), nominal_inertia(values), gains, values['period'])
