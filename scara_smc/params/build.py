"""Core objects from parameter values (the dotted names of parameter_definitions.yaml).

The one place where parameter names meet the ROS-free core: the nodes, the simulator and the
sweep all call these builders, so a value means the same thing everywhere. The values are
checked before they get here (parameters.check_values: the definitions, then
scara_smc.params.rules); the builders only build. What only the machine can refuse (a scheduling
request) is a ParameterError naming the parameter.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, Mapping

from scara_smc.core.arm import (
    ArmParameters,
    inverse_kinematics,
    nominal_task_inertia,
    with_tip_payload,
)
from scara_smc.core.disturbance import DelayLine, TipDisturbance
from scara_smc.core.dynamics import ArmState, PlantParameters
from scara_smc.core.encoder import Encoder
from scara_smc.core.laws import ControlLaw, Controller, LawModel, laws
from scara_smc.core.trajectory import StraightLinePath, whole_periods
from scara_smc.params import parameters
from scara_smc.params.node_parameters import ArmValues, PathValues
from scara_smc.params.parameters import ParameterError
from scara_smc.rt.realtime import (
    REAL_TIME_POLICIES,
    RequestError,
    SchedulingRequest,
    available_cpus,
    check_request,
    parse_cpu_list,
)
from scara_smc.rt.runaway import RunawayBudget

Values = Mapping[str, Any]


def _pair(values: Values, name: str) -> tuple[float, float]:
    return (values[name][0], values[name][1])


def arm_parameters(values: Values) -> ArmParameters:
    """ArmParameters from ``arm.*``."""
    arm = ArmValues.from_values(values)
    return ArmParameters(arm.p1, arm.p2, arm.p3, arm.link1_length, arm.link2_length)


def robot_description(values: Values) -> str:
    """The URDF of the arm from ``arm.*``, ``joint_names``, ``torque_limits`` and
    ``frame_id`` (core.description)."""
    from scara_smc.core.description import urdf
    return urdf(arm_parameters(values), values['joint_names'], values['torque_limits'],
                values['frame_id'])


def path(values: Values) -> StraightLinePath:
    """The straight-line path from ``path.*``."""
    path = PathValues.from_values(values)
    return StraightLinePath((path.start[0], path.start[1]), (path.end[0], path.end[1]),
                            path.ramp_up_duration, path.cruise_duration,
                            path.ramp_down_duration, path.hold_duration)


def cruise_window(values: Values) -> tuple[float, float]:
    """(start, end) of the path's constant-velocity stretch, s from the start of the run:
    after the 1 - cos ramp up, for path.cruise_duration."""
    path = PathValues.from_values(values)
    return path.ramp_up_duration, path.ramp_up_duration + path.cruise_duration


def sample_count(period: float, duration: float) -> int:
    """Number of periods in the experiment; the run has sample_count + 1 samples (0..N).
    ValueError unless ``duration`` is a whole number of periods (core whole_periods)."""
    count = whole_periods(period, duration)
    if count is None:
        raise ValueError(f'{duration} s is not a whole number of {period} s periods')
    return count


def evaluation_every(values: Values) -> int:
    """Samples between publications of the evaluation streams (true state, F, sigma, e) in
    the run's time mode: evaluation_period_samples.lock_step or .real_time."""
    return values[f"evaluation_period_samples.{values['time_mode']}"]


def sample_time(k: int, period: float) -> float:
    """Time of sample k, s: k T."""
    return k * period


@dataclass(frozen=True)
class ExperimentSetup:
    """The plant side of one run, built once from parameter values (experiment_setup):
    what the plant node, the simulator and the sweep all run (closed_loop.PlantSide).

    plant: the physical arm. initial_state: at rest at the initial pose. encoder: of both
    joints. disturbance: the tip force over time. measurement_delay_samples: how late the
    readings are handed on. path: the setpoints. period: T, s. samples: N + 1 (k = 0..N).
    """

    plant: PlantParameters
    initial_state: ArmState
    encoder: Encoder
    disturbance: TipDisturbance
    measurement_delay_samples: int
    path: StraightLinePath
    period: float
    samples: int

    def delay_line(self) -> DelayLine:
        """A fresh delay line of the measurements."""
        return DelayLine(self.measurement_delay_samples)

    def sample_time(self, k: int) -> float:
        """Time of sample k, s."""
        return sample_time(k, self.period)


def experiment_setup(values: Values) -> ExperimentSetup:
    """The run's plant side from the plant's parameter values (it declares path.* too)."""
    line = path(values)
    return ExperimentSetup(
        plant=plant_parameters(values), initial_state=initial_state(values),
        encoder=encoder(values), disturbance=tip_disturbance(values),
        measurement_delay_samples=values['measurement_delay_samples'], path=line,
        period=values['period'], samples=sample_count(values['period'], line.duration) + 1)


def encoder(values: Values) -> Encoder:
    """The joint encoders from ``encoder_counts_per_revolution``."""
    return Encoder(values['encoder_counts_per_revolution'])


def plant_parameters(values: Values) -> PlantParameters:
    """The physical plant: ``arm.*`` plus ``payload_mass`` at the tip, friction times
    ``friction_scale``, torque limits and sub-steps (the tip force is set per period)."""
    scale = values['friction_scale']
    friction = _pair(values, 'coulomb_friction')
    return PlantParameters(with_tip_payload(arm_parameters(values), values['payload_mass']),
                           (friction[0] * scale, friction[1] * scale),
                           _pair(values, 'torque_limits'), values['integration_substeps'])


def tip_disturbance(values: Values) -> TipDisturbance:
    """The external tip force from ``tip_disturbance_*``."""
    return TipDisturbance(_pair(values, 'tip_disturbance_force'),
                          values['tip_disturbance_profile'], values['tip_disturbance_start'],
                          values['tip_disturbance_frequency'])


def initial_state(values: Values) -> ArmState:
    """The arm at rest at its initial pose (``initial_pose``)."""
    if values['initial_pose'] == 'joint_positions':
        q = _pair(values, 'initial_joint_positions')
    else:
        q = inverse_kinematics(arm_parameters(values), path(values).start, values['elbow_sign'])
    return ArmState(q, (0.0, 0.0))


def law_gains(values: Values, law: str | None = None):
    """Gains of ``law`` (default: the selected ``control_law``) from ``<law>.*``."""
    law = law or values['control_law']
    if law not in LAWS:
        raise ParameterError(f"parameter 'control_law' = {parameters.shown(law)}: unknown; "
                             'allowed: ' + ', '.join(LAWS))
    gains_type = LAWS[law].Gains
    return gains_type(**{f.name: _gain(values[f'{law}.{f.name}']) for f in fields(gains_type)})


def _gain(value):
    return tuple(value) if isinstance(value, (list, tuple)) else value


def nominal_inertia(values: Values) -> tuple[float, float]:
    """Mn (eq. 57) at ``nominal_configuration`` for the nominal arm ``arm.*``, kg."""
    return nominal_task_inertia(arm_parameters(values), _pair(values, 'nominal_configuration'))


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
        raise ParameterError(f"parameter 'scheduling.cpus' = {parameters.shown(text)}: "
                             f'{error}') from None
    idle = values['scheduling.cpu_idle']
    request = SchedulingRequest(
        policy=policy, priority=values['scheduling.priority'], cpus=cpus,
        lock_memory=lock == 'locked' or (lock == 'auto' and real_time),
        idle_poll=idle == 'poll' or (idle == 'auto' and real_time),
        cpu_time_limit_s=values['scheduling.cpu_time_limit'],
        loop_thread_only=values['scheduling.threads'] == 'loop',
        required=values['scheduling.required'])
    try:
        check_request(request)
    except RequestError as error:
        name = f'scheduling.{error.field}'
        raise ParameterError(f"parameter '{name}' = {parameters.shown(values[name])}: "
                             f'{error}') from None
    return request


def runaway_budget(values: Values) -> RunawayBudget:
    """What the process's watchdog allows its real-time threads (``scheduling.runaway_*``)."""
    window = values['scheduling.runaway_window']
    return RunawayBudget(share=values['scheduling.runaway_budget'], window_s=window,
                         check_period_s=window / 10,
                         startup_window_s=max(values['scheduling.runaway_startup_window'],
                                              window),
                         starvation_s=values['scheduling.runaway_starvation'])


def auto_cpus(node: str) -> tuple[int, ...]:
    """The CPU of ``node`` under scheduling.cpus 'auto' (see PACING_NODE)."""
    cpus = available_cpus()
    if len(cpus) < 2:
        return ()
    return (cpus[-1],) if node == PACING_NODE else (cpus[-2],)


def check_graph(values: Mapping[str, Values]) -> None:
    """Build what each node builds at start from checked ``values`` (node -> values) and
    check each node's scheduling request on this machine, before any node starts."""
    experiment_setup(values['plant'])
    path(values['trajectory'])
    control_law(values['controller'])
    for node, node_values in values.items():
        scheduling_request(node_values, node)


# Every law by name (core.laws.laws: this package's and the registered ones), in the order
# of control_law's choices.
LAWS: dict[str, type[ControlLaw]] = laws()


def law_model(values: Values) -> LawModel:
    """What the controller's law knows: ``arm.*``, Mn at ``nominal_configuration``, ``period``."""
    return LawModel(arm_parameters(values), nominal_inertia(values), values['period'])


def control_law(values: Values, law: str | None = None, gains=None) -> ControlLaw:
    """``law`` (default: ``control_law``) with ``gains`` (default: from ``<law>.*``)."""
    law = law or values['control_law']
    return LAWS[law](law_model(values), law_gains(values, law) if gains is None else gains)


def controller(values: Values) -> Controller:
    """The controller's law with its state, one sample at a time (its output checked)."""
    return Controller(control_law(values), values['control_law'])
