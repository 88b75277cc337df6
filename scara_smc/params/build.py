"""Core objects from parameter values (the dotted names of parameter_definitions.yaml).

The one place where parameter names meet the ROS-free core: the nodes, the simulator and the
sweep all call these builders, so a value means the same thing everywhere. The values are
checked before they get here (parameters.check_values: the definitions, then
scara_smc.params.rules); the builders only build. What only the machine can refuse (a scheduling
request) is a ParameterError naming the parameter.
"""
from __future__ import annotations

from dataclasses import fields
from typing import Any, Mapping

from scara_smc.core.arm import (
    ArmParameters,
    inverse_kinematics,
    nominal_task_inertia,
    with_tip_payload,
)
from scara_smc.core.disturbance import TipDisturbance
from scara_smc.core.dynamics import ArmState, PlantParameters
from scara_smc.core.encoder import Encoder
from scara_smc.core.laws import ControlLaw, Controller, LawModel, laws
from scara_smc.core.setup import ExperimentSetup
from scara_smc.core.trajectory import StraightLinePath, whole_periods
from scara_smc.params import parameters
from scara_smc.params.node_parameters import ArmValues, PathValues
from scara_smc.params.parameters import ParameterError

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
