"""Core objects from a node's typed parameters (params.node_parameters, generated from
parameter_definitions.yaml).

The one place where parameters meet the ROS-free core: the nodes, the simulator and the
sweep all call these builders with the typed groups they hold, so a value means the same
thing everywhere. The values are checked before they get here (parameters.check_values: the
definitions, then scara_smc.params.rules); the builders only build. A law's gains are read
through its own Gains (law_gains: ``<law>.<field>``, the law's definitions).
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
from scara_smc.params import errors
from scara_smc.params.errors import ParameterError
from scara_smc.params.node_parameters import (
    ArmValues,
    ControllerNodeParameters,
    PathValues,
    PlantNodeParameters,
)

Values = Mapping[str, Any]


def _pair(value) -> tuple[float, float]:
    return (value[0], value[1])


def arm_parameters(arm: ArmValues) -> ArmParameters:
    """ArmParameters from ``arm.*``."""
    return ArmParameters(arm.p1, arm.p2, arm.p3, arm.link1_length, arm.link2_length)


def robot_description(plant: PlantNodeParameters) -> str:
    """The URDF of the arm from ``arm.*``, ``joint_names``, ``torque_limits`` and
    ``frame_id`` (core.description)."""
    from scara_smc.core.description import urdf
    return urdf(arm_parameters(plant.arm), list(plant.joint_names), list(plant.torque_limits),
                plant.frame_id)


def path(path: PathValues) -> StraightLinePath:
    """The straight-line path from ``path.*``."""
    return StraightLinePath((path.start[0], path.start[1]), (path.end[0], path.end[1]),
                            path.ramp_up_duration, path.cruise_duration,
                            path.ramp_down_duration, path.hold_duration)


def cruise_window(path: PathValues) -> tuple[float, float]:
    """(start, end) of the path's constant-velocity stretch, s from the start of the run:
    after the 1 - cos ramp up, for path.cruise_duration."""
    return path.ramp_up_duration, path.ramp_up_duration + path.cruise_duration


def sample_count(period: float, duration: float) -> int:
    """Number of periods in the experiment; the run has sample_count + 1 samples (0..N).
    ValueError unless ``duration`` is a whole number of periods (core whole_periods)."""
    count = whole_periods(period, duration)
    if count is None:
        raise ValueError(f'{duration} s is not a whole number of {period} s periods')
    return count


def evaluation_every(node: PlantNodeParameters | ControllerNodeParameters) -> int:
    """Samples between publications of the evaluation streams (true state, F, sigma, e) in
    the run's time mode: evaluation_period_samples.lock_step or .real_time."""
    every = node.evaluation_period_samples
    return every.lock_step if node.time_mode == 'lock_step' else every.real_time


def experiment_setup(plant: PlantNodeParameters) -> ExperimentSetup:
    """The run's plant side from the plant's parameters (it declares path.* too)."""
    line = path(plant.path)
    return ExperimentSetup(
        plant=plant_parameters(plant), initial_state=initial_state(plant),
        encoder=encoder(plant), disturbance=tip_disturbance(plant),
        measurement_delay_samples=plant.measurement_delay_samples, path=line,
        period=plant.period, samples=sample_count(plant.period, line.duration) + 1)


def encoder(plant: PlantNodeParameters) -> Encoder:
    """The joint encoders from ``encoder_counts_per_revolution``."""
    return Encoder(plant.encoder_counts_per_revolution)


def plant_parameters(plant: PlantNodeParameters) -> PlantParameters:
    """The physical plant: ``arm.*`` plus ``payload_mass`` at the tip, friction times
    ``friction_scale``, torque limits and sub-steps (the tip force is set per period).
    ``payload_mass`` and ``friction_scale`` may be arrays of one value per run (a sweep)."""
    scale = plant.friction_scale
    friction = _pair(plant.coulomb_friction)
    return PlantParameters(with_tip_payload(arm_parameters(plant.arm), plant.payload_mass),
                           (friction[0] * scale, friction[1] * scale),
                           _pair(plant.torque_limits), plant.integration_substeps)


def tip_disturbance(plant: PlantNodeParameters) -> TipDisturbance:
    """The external tip force from ``tip_disturbance_*``."""
    return TipDisturbance(_pair(plant.tip_disturbance_force), plant.tip_disturbance_profile,
                          plant.tip_disturbance_start, plant.tip_disturbance_frequency)


def initial_state(plant: PlantNodeParameters) -> ArmState:
    """The arm at rest at its initial pose (``initial_pose``)."""
    if plant.initial_pose == 'joint_positions':
        q = _pair(plant.initial_joint_positions)
    else:
        q = inverse_kinematics(arm_parameters(plant.arm), path(plant.path).start,
                               plant.elbow_sign)
    return ArmState(q, (0.0, 0.0))


def law_gains(values: Values, law: str):
    """Gains of ``law`` from ``<law>.*`` of the controller's resolved ``values``, read
    through the law's Gains fields (the law's own definitions of its parameters)."""
    if law not in LAWS:
        raise ParameterError(f"parameter 'control_law' = {errors.shown(law)}: unknown; "
                             'allowed: ' + ', '.join(LAWS))
    gains_type = LAWS[law].Gains
    return gains_type(**{f.name: _gain(values[f'{law}.{f.name}']) for f in fields(gains_type)})


def _gain(value):
    return tuple(value) if isinstance(value, (list, tuple)) else value


def nominal_inertia(controller: ControllerNodeParameters) -> tuple[float, float]:
    """Mn (eq. 57) at ``nominal_configuration`` for the nominal arm ``arm.*``, kg."""
    return nominal_task_inertia(arm_parameters(controller.arm),
                                _pair(controller.nominal_configuration))


# Every law by name (core.laws.laws: this package's and the registered ones), in the order
# of control_law's choices.
LAWS: dict[str, type[ControlLaw]] = laws()


def law_model(controller: ControllerNodeParameters) -> LawModel:
    """What the controller's law knows: ``arm.*``, Mn at ``nominal_configuration``, ``period``."""
    return LawModel(arm_parameters(controller.arm), nominal_inertia(controller),
                    controller.period)


def control_law(controller: ControllerNodeParameters, gains, law: str | None = None
                ) -> ControlLaw:
    """``law`` (default: ``control_law``) with ``gains`` (its Gains: law_gains)."""
    return LAWS[law or controller.control_law](law_model(controller), gains)


def controller(controller: ControllerNodeParameters, gains) -> Controller:
    """The controller's law with its state and ``gains``, one sample at a time (its output
    checked)."""
    return Controller(control_law(controller, gains), controller.control_law)


def law_of(values: Values, law: str | None = None) -> ControlLaw:
    """The law (default: the selected ``control_law``) of the controller's resolved
    ``values``, with its gains from them."""
    params = ControllerNodeParameters.from_values(values)
    return control_law(params, law_gains(values, law or params.control_law), law)


def controller_of(values: Values) -> Controller:
    """The controller's law with its state from the controller's resolved ``values``."""
    params = ControllerNodeParameters.from_values(values)
    return controller(params, law_gains(values, params.control_law))
