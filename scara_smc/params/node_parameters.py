"""Typed parameters of each node, generated from config/parameter_definitions.yaml
by scara_smc.tools.parameter_classes: do not edit; run
``python -m scara_smc.tools.parameter_classes`` after changing the definitions."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping


@dataclass(frozen=True)
class GraphNodesValues:
    """The graph_nodes.* parameters of: plant, trajectory, controller."""

    # The plant's node name, relative to each node's namespace or absolute: the only node whose ...
    plant: str
    # The trajectory generator's node name, the only publisher of setpoints.
    trajectory: str
    # The controller's node name, the only publisher of commands.
    controller: str

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> GraphNodesValues:
        """From resolved values by dotted name (parameters.node_values)."""
        return cls(
            plant=values['graph_nodes.plant'],
            trajectory=values['graph_nodes.trajectory'],
            controller=values['graph_nodes.controller'],
        )


@dataclass(frozen=True)
class EvaluationPeriodSamplesValues:
    """The evaluation_period_samples.* parameters of: plant, controller."""

    # lock_step: plant/true_joint_states and the controller's force, sliding_surface and trackin...
    lock_step: int
    # real_time: the same on every n-th sample. Each of these publications costs its writer abou...
    real_time: int

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> EvaluationPeriodSamplesValues:
        """From resolved values by dotted name (parameters.node_values)."""
        return cls(
            lock_step=values['evaluation_period_samples.lock_step'],
            real_time=values['evaluation_period_samples.real_time'],
        )


@dataclass(frozen=True)
class ArmValues:
    """The arm.* parameters of: plant, controller."""

    # Inertia parameter p1 of M(q), eq. (38). [kg m^2]
    p1: float
    # Inertia parameter p2 of M(q), eq. (38). [kg m^2]
    p2: float
    # Inertia parameter p3 of M(q), eq. (38). [kg m^2]
    p3: float
    # Length L1 of link 1 (base to elbow). [m]
    link1_length: float
    # Length L2 of link 2 (elbow to tip). [m]
    link2_length: float

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> ArmValues:
        """From resolved values by dotted name (parameters.node_values)."""
        return cls(
            p1=values['arm.p1'],
            p2=values['arm.p2'],
            p3=values['arm.p3'],
            link1_length=values['arm.link1_length'],
            link2_length=values['arm.link2_length'],
        )


@dataclass(frozen=True)
class PathValues:
    """The path.* parameters of: plant, trajectory, controller."""

    # Start point (x, y) of the straight-line path in base_link. [m]
    start: tuple[float, ...]
    # End point (x, y) of the straight-line path in base_link. [m]
    end: tuple[float, ...]
    # Duration of the 1 - cos acceleration ramp. [s]
    ramp_up_duration: float
    # Duration of the constant-speed segment. [s]
    cruise_duration: float
    # Duration of the 1 - cos deceleration ramp. [s]
    ramp_down_duration: float
    # Time the tip holds the end point; the experiment lasts ramps + cruise + hold. [s]
    hold_duration: float
    # Smallest distance the path may come to the boundary of the reachable annulus |L1 - L2| <= ...
    workspace_margin: float

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> PathValues:
        """From resolved values by dotted name (parameters.node_values)."""
        return cls(
            start=tuple(values['path.start']),
            end=tuple(values['path.end']),
            ramp_up_duration=values['path.ramp_up_duration'],
            cruise_duration=values['path.cruise_duration'],
            ramp_down_duration=values['path.ramp_down_duration'],
            hold_duration=values['path.hold_duration'],
            workspace_margin=values['path.workspace_margin'],
        )


@dataclass(frozen=True)
class LoopCriteriaValues:
    """The loop_criteria.* parameters of: plant."""

    # real_time: a run whose share of periods answered by a command before the next deadline (in...
    min_in_time_share: float
    # real_time: more deadlines missed than this (the plant woke after a later deadline had pass...
    max_missed_periods: int
    # real_time: more periods in safe torque off than this (no valid command for command_timeout...
    max_torque_off_periods: int
    # Any time mode: a largest tracking error |x_d - x| (from the controller's measured error) a...
    max_tracking_error: float

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> LoopCriteriaValues:
        """From resolved values by dotted name (parameters.node_values)."""
        return cls(
            min_in_time_share=values['loop_criteria.min_in_time_share'],
            max_missed_periods=values['loop_criteria.max_missed_periods'],
            max_torque_off_periods=values['loop_criteria.max_torque_off_periods'],
            max_tracking_error=values['loop_criteria.max_tracking_error'],
        )


@dataclass(frozen=True)
class SchedulingValues:
    """The scheduling.* parameters of: plant, trajectory, controller, recorder."""

    # Linux scheduling policy of the node's process, given to every thread (the DDS threads incl...
    policy: str
    # Static priority under fifo or rr (99 highest; the kernel's own real-time threads run at 50...
    priority: int
    # CPUs the process may run on, in the Linux list format ('1', '0,1', '2-3'); empty to leave ...
    cpus: str
    # locked: mlockall(MCL_CURRENT | MCL_FUTURE) before rclpy.init, so that no page fault stalls...
    lock_memory: str
    # poll: hold a 0 us CPU latency request (/dev/cpu_dma_latency) while the node runs, so that ...
    cpu_idle: str
    # Under fifo or rr, the CPU time one thread may use without blocking before the kernel ends ...
    cpu_time_limit: float
    # Which threads get the policy and priority under fifo or rr, once the node is built. loop: ...
    threads: str
    # Under fifo or rr, the CPU time the process's real-time threads may use together over runaw...
    runaway_budget: float
    # The window over which runaway_budget is measured; the watchdog looks every tenth of it, so...
    runaway_window: float
    # Under fifo or rr, the watchdog also demotes the process when a normal-priority canary of i...
    runaway_starvation: float
    # The window of runaway_budget from the process's start until its loop runs: start-up (impor...
    runaway_startup_window: float
    # true: a refused scheduling request (policy, priority, cpus or memory lock) stops the node ...
    required: bool

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> SchedulingValues:
        """From resolved values by dotted name (parameters.node_values)."""
        return cls(
            policy=values['scheduling.policy'],
            priority=values['scheduling.priority'],
            cpus=values['scheduling.cpus'],
            lock_memory=values['scheduling.lock_memory'],
            cpu_idle=values['scheduling.cpu_idle'],
            cpu_time_limit=values['scheduling.cpu_time_limit'],
            threads=values['scheduling.threads'],
            runaway_budget=values['scheduling.runaway_budget'],
            runaway_window=values['scheduling.runaway_window'],
            runaway_starvation=values['scheduling.runaway_starvation'],
            runaway_startup_window=values['scheduling.runaway_startup_window'],
            required=values['scheduling.required'],
        )


@dataclass(frozen=True)
class PlantNodeParameters:
    """The parameters of: plant."""

    # Names of the base and elbow joints, in that order.
    joint_names: tuple[str, ...]
    # Servo sample period T. [s]
    period: float
    # lock_step: the plant publishes simulated time on /clock and advances a period only when th...
    time_mode: str
    # joint_state: sensor_msgs/JointState with names and effort on joint_commands, stamped with ...
    command_interface: str
    # Frame of the setpoints, of the task-space force and of the markers: the arm's base, the ro...
    frame_id: str
    # Markers for viewers (visualization_msgs/MarkerArray on ~/markers, in frame_id) on every n-...
    marker_period_samples: int
    # Fully qualified name of a node (a recorder) that must have subscribed to every per-period ...
    required_subscriber: str
    graph_nodes: GraphNodesValues
    # Wall-clock interval at which each node looks for unexpected publishers on its inputs. At l...
    graph_check_period: float
    # Wall-clock interval between loop statistics on /diagnostics. At least 10 ms: a shorter one...
    diagnostics_period: float
    evaluation_period_samples: EvaluationPeriodSamplesValues
    arm: ArmValues
    path: PathValues
    # Coulomb friction torques f1, f2 of the base and elbow joints. [N m]
    coulomb_friction: tuple[float, ...]
    # Amplifier saturation of the base and elbow torques. [N m]
    torque_limits: tuple[float, ...]
    # Encoder counts per joint revolution; the position quantum is 2 pi / N rad.
    encoder_counts_per_revolution: int
    # RK4 sub-steps per period (friction reversals are resolved to one sub-step).
    integration_substeps: int
    # from_path: start at rest with the tip on path.start (inverse kinematics, branch elbow_sign...
    initial_pose: str
    # Inverse-kinematics branch, the sign of q2.
    elbow_sign: int
    # Initial joint angles when initial_pose is joint_positions. [rad]
    initial_joint_positions: tuple[float, ...]
    # Amplitude of the external force the environment applies to the tip (base_link frame); the ...
    tip_disturbance_force: tuple[float, ...]
    # constant: always the amplitude; step: the amplitude from tip_disturbance_start on; sinusoi...
    tip_disturbance_profile: str
    # Onset of a step or sinusoidal tip force. [s]
    tip_disturbance_start: float
    # Frequency f of a sinusoidal tip force. [Hz]
    tip_disturbance_frequency: float
    # Point mass carried at the tip (adds m (L1^2 + L2^2), m L2^2, m L1 L2 to p1, p2, p3); the c...
    payload_mass: float
    # The plant's Coulomb friction is coulomb_friction times this.
    friction_scale: float
    # Joint states report the encoders as they read this many samples earlier (sensor and transp...
    measurement_delay_samples: int
    # Drive the lifecycle by itself, as a lifecycle manager would: configure at start, then acti...
    autostart: bool
    # What the plant does after the last sample. idle: stays up (services, parameters, /diagnost...
    after_run: str
    # Wall-clock interval of the final joint state with after_run hold. At least 10 ms: a shorte...
    hold_publish_period: float
    # With autostart, wall time to wait after the graph is connected before sample 0; also the t...
    start_settle_time: float
    # lock_step: wall time the plant waits for the command answering a state; past it the experi...
    lock_step_timeout: float
    # real_time: with no valid command for this many of its periods the plant applies zero torqu...
    command_timeout_periods: int
    # real_time: on its start the plant announces the stamp of sample 0 (latched, on ~/run_start...
    start_lead_periods: int
    # real_time: after a stall (the host, or a publish that blocked), each period spends at most...
    catch_up_share: float
    loop_criteria: LoopCriteriaValues
    # real_time: a period counts as late when the plant wakes more than this fraction of a perio...
    late_period_tolerance: float
    scheduling: SchedulingValues
    # real_time: the plant sleeps (handling messages) until this long before each absolute deadl...
    deadline_spin_margin: float
    # lock_step: /clock is published on every n-th sample (1 = every sample). Nodes take their t...
    clock_period_samples: int

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> PlantNodeParameters:
        """From resolved values by dotted name (parameters.node_values)."""
        return cls(
            joint_names=tuple(values['joint_names']),
            period=values['period'],
            time_mode=values['time_mode'],
            command_interface=values['command_interface'],
            frame_id=values['frame_id'],
            marker_period_samples=values['marker_period_samples'],
            required_subscriber=values['required_subscriber'],
            graph_nodes=GraphNodesValues.from_values(values),
            graph_check_period=values['graph_check_period'],
            diagnostics_period=values['diagnostics_period'],
            evaluation_period_samples=EvaluationPeriodSamplesValues.from_values(values),
            arm=ArmValues.from_values(values),
            path=PathValues.from_values(values),
            coulomb_friction=tuple(values['coulomb_friction']),
            torque_limits=tuple(values['torque_limits']),
            encoder_counts_per_revolution=values['encoder_counts_per_revolution'],
            integration_substeps=values['integration_substeps'],
            initial_pose=values['initial_pose'],
            elbow_sign=values['elbow_sign'],
            initial_joint_positions=tuple(values['initial_joint_positions']),
            tip_disturbance_force=tuple(values['tip_disturbance_force']),
            tip_disturbance_profile=values['tip_disturbance_profile'],
            tip_disturbance_start=values['tip_disturbance_start'],
            tip_disturbance_frequency=values['tip_disturbance_frequency'],
            payload_mass=values['payload_mass'],
            friction_scale=values['friction_scale'],
            measurement_delay_samples=values['measurement_delay_samples'],
            autostart=values['autostart'],
            after_run=values['after_run'],
            hold_publish_period=values['hold_publish_period'],
            start_settle_time=values['start_settle_time'],
            lock_step_timeout=values['lock_step_timeout'],
            command_timeout_periods=values['command_timeout_periods'],
            start_lead_periods=values['start_lead_periods'],
            catch_up_share=values['catch_up_share'],
            loop_criteria=LoopCriteriaValues.from_values(values),
            late_period_tolerance=values['late_period_tolerance'],
            scheduling=SchedulingValues.from_values(values),
            deadline_spin_margin=values['deadline_spin_margin'],
            clock_period_samples=values['clock_period_samples'],
        )


@dataclass(frozen=True)
class TrajectoryArmValues:
    """The arm.* parameters of: trajectory."""

    # Length L1 of link 1 (base to elbow). [m]
    link1_length: float
    # Length L2 of link 2 (elbow to tip). [m]
    link2_length: float

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> TrajectoryArmValues:
        """From resolved values by dotted name (parameters.node_values)."""
        return cls(
            link1_length=values['arm.link1_length'],
            link2_length=values['arm.link2_length'],
        )


@dataclass(frozen=True)
class TrajectoryNodeParameters:
    """The parameters of: trajectory."""

    # Servo sample period T. [s]
    period: float
    # lock_step: the plant publishes simulated time on /clock and advances a period only when th...
    time_mode: str
    # Frame of the setpoints, of the task-space force and of the markers: the arm's base, the ro...
    frame_id: str
    # Markers for viewers (visualization_msgs/MarkerArray on ~/markers, in frame_id) on every n-...
    marker_period_samples: int
    # Fully qualified name of a node (a recorder) that must have subscribed to every per-period ...
    required_subscriber: str
    graph_nodes: GraphNodesValues
    # Wall-clock interval at which each node looks for unexpected publishers on its inputs. At l...
    graph_check_period: float
    # Wall-clock interval between loop statistics on /diagnostics. At least 10 ms: a shorter one...
    diagnostics_period: float
    arm: TrajectoryArmValues
    path: PathValues
    # Drive the lifecycle by itself, as a lifecycle manager would: configure at start, then acti...
    autostart: bool
    # real_time: after a stall (the host, or a publish that blocked), each period spends at most...
    catch_up_share: float
    scheduling: SchedulingValues
    # lock_step: /clock is published on every n-th sample (1 = every sample). Nodes take their t...
    clock_period_samples: int
    # real_time: the trajectory wakes every this many periods and publishes the setpoints up to ...
    setpoint_batch_samples: int
    # real_time: where in the period the trajectory's batches go out, as a fraction of the perio...
    setpoint_phase: float
    # Setpoints are published this many samples ahead of the clock, so the controller always hol...
    lookahead_samples: int

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> TrajectoryNodeParameters:
        """From resolved values by dotted name (parameters.node_values)."""
        return cls(
            period=values['period'],
            time_mode=values['time_mode'],
            frame_id=values['frame_id'],
            marker_period_samples=values['marker_period_samples'],
            required_subscriber=values['required_subscriber'],
            graph_nodes=GraphNodesValues.from_values(values),
            graph_check_period=values['graph_check_period'],
            diagnostics_period=values['diagnostics_period'],
            arm=TrajectoryArmValues.from_values(values),
            path=PathValues.from_values(values),
            autostart=values['autostart'],
            catch_up_share=values['catch_up_share'],
            scheduling=SchedulingValues.from_values(values),
            clock_period_samples=values['clock_period_samples'],
            setpoint_batch_samples=values['setpoint_batch_samples'],
            setpoint_phase=values['setpoint_phase'],
            lookahead_samples=values['lookahead_samples'],
        )


@dataclass(frozen=True)
class ControllerNodeParameters:
    """The parameters of: controller."""

    # Names of the base and elbow joints, in that order.
    joint_names: tuple[str, ...]
    # Servo sample period T. [s]
    period: float
    # lock_step: the plant publishes simulated time on /clock and advances a period only when th...
    time_mode: str
    # joint_state: sensor_msgs/JointState with names and effort on joint_commands, stamped with ...
    command_interface: str
    # Frame of the setpoints, of the task-space force and of the markers: the arm's base, the ro...
    frame_id: str
    # Fully qualified name of a node (a recorder) that must have subscribed to every per-period ...
    required_subscriber: str
    graph_nodes: GraphNodesValues
    # Wall-clock interval at which each node looks for unexpected publishers on its inputs. At l...
    graph_check_period: float
    # Wall-clock interval between loop statistics on /diagnostics. At least 10 ms: a shorter one...
    diagnostics_period: float
    evaluation_period_samples: EvaluationPeriodSamplesValues
    arm: ArmValues
    path: PathValues
    # Drive the lifecycle by itself, as a lifecycle manager would: configure at start, then acti...
    autostart: bool
    # real_time: with no joint state for this many periods the controller reports its input stal...
    state_timeout_periods: int
    scheduling: SchedulingValues
    # The control law the controller runs: a module of scara_smc/core/laws (its equations in <co...
    control_law: str
    # Joint angles where the nominal inertia Mn is the diagonal of the task-space inertia (eq. 5...
    nominal_configuration: tuple[float, ...]

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> ControllerNodeParameters:
        """From resolved values by dotted name (parameters.node_values)."""
        return cls(
            joint_names=tuple(values['joint_names']),
            period=values['period'],
            time_mode=values['time_mode'],
            command_interface=values['command_interface'],
            frame_id=values['frame_id'],
            required_subscriber=values['required_subscriber'],
            graph_nodes=GraphNodesValues.from_values(values),
            graph_check_period=values['graph_check_period'],
            diagnostics_period=values['diagnostics_period'],
            evaluation_period_samples=EvaluationPeriodSamplesValues.from_values(values),
            arm=ArmValues.from_values(values),
            path=PathValues.from_values(values),
            autostart=values['autostart'],
            state_timeout_periods=values['state_timeout_periods'],
            scheduling=SchedulingValues.from_values(values),
            control_law=values['control_law'],
            nominal_configuration=tuple(values['nominal_configuration']),
        )


@dataclass(frozen=True)
class RecorderNodeParameters:
    """The parameters of: recorder."""

    # lock_step: the plant publishes simulated time on /clock and advances a period only when th...
    time_mode: str
    scheduling: SchedulingValues

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> RecorderNodeParameters:
        """From resolved values by dotted name (parameters.node_values)."""
        return cls(
            time_mode=values['time_mode'],
            scheduling=SchedulingValues.from_values(values),
        )


@dataclass(frozen=True)
class GraphArmValues:
    """The arm.* parameters of: every node of the graph (scara_smc.registry)."""

    # Length L1 of link 1 (base to elbow). [m]
    link1_length: float
    # Length L2 of link 2 (elbow to tip). [m]
    link2_length: float

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> GraphArmValues:
        """From resolved values by dotted name (parameters.node_values)."""
        return cls(
            link1_length=values['arm.link1_length'],
            link2_length=values['arm.link2_length'],
        )


@dataclass(frozen=True)
class GraphNodeParameters:
    """The parameters of: every node of the graph (scara_smc.registry)."""

    # Servo sample period T. [s]
    period: float
    # lock_step: the plant publishes simulated time on /clock and advances a period only when th...
    time_mode: str
    # Frame of the setpoints, of the task-space force and of the markers: the arm's base, the ro...
    frame_id: str
    # Fully qualified name of a node (a recorder) that must have subscribed to every per-period ...
    required_subscriber: str
    graph_nodes: GraphNodesValues
    # Wall-clock interval at which each node looks for unexpected publishers on its inputs. At l...
    graph_check_period: float
    # Wall-clock interval between loop statistics on /diagnostics. At least 10 ms: a shorter one...
    diagnostics_period: float
    arm: GraphArmValues
    path: PathValues
    # Drive the lifecycle by itself, as a lifecycle manager would: configure at start, then acti...
    autostart: bool
    scheduling: SchedulingValues

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> GraphNodeParameters:
        """From resolved values by dotted name (parameters.node_values)."""
        return cls(
            period=values['period'],
            time_mode=values['time_mode'],
            frame_id=values['frame_id'],
            required_subscriber=values['required_subscriber'],
            graph_nodes=GraphNodesValues.from_values(values),
            graph_check_period=values['graph_check_period'],
            diagnostics_period=values['diagnostics_period'],
            arm=GraphArmValues.from_values(values),
            path=PathValues.from_values(values),
            autostart=values['autostart'],
            scheduling=SchedulingValues.from_values(values),
        )


# the typed parameters of each node of the package
NODE_CLASSES: dict[str, Any] = {
    'plant': PlantNodeParameters,
    'trajectory': TrajectoryNodeParameters,
    'controller': ControllerNodeParameters,
    'recorder': RecorderNodeParameters,
}


def typed(node: str, values: Mapping[str, Any]) -> Any:
    """The typed parameters of ``node`` from its resolved values by dotted name
    (GraphNodeParameters for a node registered by another package)."""
    return NODE_CLASSES.get(node, GraphNodeParameters).from_values(values)
