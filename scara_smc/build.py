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
from scara_smc.realtime import (
    REAL_TIME_POLICIES, RequestError, SchedulingRequest, available_cpus, check_request,
    parse_cpu_list)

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


def robot_description(values: Values) -> str:
    """The URDF of the arm from ``arm.*``, ``joint_names``, ``torque_limits`` and
    ``frame_id`` (core.description)."""
    from scara_smc.core.description import urdf
    try:
        return urdf(arm_parameters(values), values['joint_names'], values['torque_limits'],
                    values['frame_id'])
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
    """Setpoints published ahead of the clock; at least one clock period (and one batch of
    setpoint_batch_samples), else the controller would wait for a setpoint that comes only
    with a clock message (a batch) that never comes."""
    lookahead, clock_every = values['lookahead_samples'], values['clock_period_samples']
    if lookahead < clock_every:
        raise ParameterError(
            f"parameter 'lookahead_samples' = {lookahead}: must be at least "
            f'clock_period_samples = {clock_every} (setpoints must reach the next clock)')
    batch = values['setpoint_batch_samples']
    if lookahead < batch:
        raise ParameterError(
            f"parameter 'lookahead_samples' = {lookahead}: must be at least "
            f'setpoint_batch_samples = {batch} (setpoints must reach the next batch)')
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


# With scheduling.cpus 'auto' under fifo or rr, the node that paces the loop takes the last
# CPU of the process's affinity and every other node the one before it: the plant and the
# controller never share a core, and a message between them never waits for the other's
# work; on one CPU nothing is pinned.
PACING_NODE = 'plant'


def scheduling_request(values: Values, node: str) -> SchedulingRequest:
    """What the process of ``node`` asks of the kernel, from ``scheduling.*`` and
    ``time_mode``.

    ``auto`` policy: fifo in real_time, other in lock_step; ``auto`` memory lock and idle
    polling: on under fifo or rr; ``auto`` CPUs: see PACING_NODE (none under other). CPUs
    must exist here.
    """
    policy = values['scheduling.policy']
    if policy == 'auto':
        policy = 'fifo' if values['time_mode'] == 'real_time' else 'other'
    real_time = policy in REAL_TIME_POLICIES
    lock = values['scheduling.lock_memory']
    text = values['scheduling.cpus']
    try:
        cpus = auto_cpus(node) if text == 'auto' and real_time else (
            () if text == 'auto' else parse_cpu_list(text))
    except ValueError as error:
        raise ParameterError(f"parameter 'scheduling.cpus' = {text!r}: {error}") from None
    idle = values['scheduling.cpu_idle']
    request = SchedulingRequest(
        policy=policy, priority=values['scheduling.priority'], cpus=cpus,
        lock_memory=lock == 'locked' or (lock == 'auto' and real_time),
        idle_poll=idle == 'poll' or (idle == 'auto' and real_time),
        cpu_time_limit_s=values['scheduling.cpu_time_limit'])
    try:
        check_request(request)
    except RequestError as error:
        name = f'scheduling.{error.field}'
        raise ParameterError(f"parameter '{name}' = {values[name]!r}: {error}") from None
    return request


def auto_cpus(node: str) -> tuple[int, ...]:
    """The CPU of ``node`` under scheduling.cpus 'auto' (see PACING_NODE)."""
    cpus = available_cpus()
    if len(cpus) < 2:
        return ()
    return (cpus[-1],) if node == PACING_NODE else (cpus[-2],)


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
    for node, node_values in values.items():
        scheduling_request(node_values, node)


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
