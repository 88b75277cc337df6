"""controller: the Cartesian sliding-mode law, once per joint state.

Subscribes
  joint_states (sensor_msgs/JointState)           measured angles and velocities
  setpoint/pose (geometry_msgs/PoseStamped)       desired tip position
  setpoint/twist (geometry_msgs/TwistStamped)     desired tip velocity
Publishes (one message per joint state, stamped with the state's stamp)
  joint_commands (sensor_msgs/JointState)         names + effort    (command_interface: joint_state)
  effort_controller/commands (std_msgs/Float64MultiArray)           (float64_multi_array)
  ~/force (geometry_msgs/WrenchStamped)           task-space force F, N
  ~/sliding_surface (geometry_msgs/Vector3Stamped)  sigma, m/s (z = 0)
  ~/tracking_error (geometry_msgs/Vector3Stamped)   e = x_d - x from the encoders, m
  /diagnostics (diagnostic_msgs/DiagnosticArray)  loop statistics
The force, sliding_surface and tracking_error go out on every n-th sample only
(evaluation_period_samples.<time_mode>); the command on every one.
The gains of every law (<law>.*) can be changed while running (ros2 param set); those of the
running law take effect at the next sample. A value outside its definition is refused with
the reason.
"""
from __future__ import annotations

import time
from typing import Any

from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped, WrenchStamped
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from scara_smc.core.laws import LawFailure
from scara_smc.core.setpoints import SetpointBuffer
from scara_smc.names import (
    COMMAND_TOPICS,
    FORCE,
    JOINT_STATES,
    LOOP_TASK,
    SETPOINT_POSE,
    SETPOINT_TWIST,
    SLIDING_SURFACE,
    TRACKING_ERROR,
    private,
)
from scara_smc.nodes import wire
from scara_smc.nodes.diagnostics import (
    ERROR,
    OK,
    WARN,
    RateLimitedLog,
)
from scara_smc.nodes.graph import MatchGate, graph_node_name
from scara_smc.nodes.messages import (
    MessageError,
    checked_setpoint,
    finite_values,
    ordered_joint_values,
    to_ns,
)
from scara_smc.nodes.process_node import ProcessNode, Status
from scara_smc.nodes.ros_parameters import (
    check_parameter_changes,
    plain,
    watch_start_parameters,
)
from scara_smc.nodes.runtime import run_nodes
from scara_smc.params import build
from scara_smc.params.node_parameters import ControllerNodeParameters
from scara_smc.rt.controller_loop import Answer, ControllerLoop, StateOutcome, Verdict
from scara_smc.rt.loop_statistics import CpuPerPeriod
from scara_smc.rt.realtime import period_ns


class ControllerNode(ProcessNode):
    """Runs the control law on every joint state and publishes the effort command
    (lifecycle: see scara_smc.nodes.process_node; it activates itself once configured, and
    while inactive it commands nothing)."""

    kind = default_name = 'controller'
    parameter_class = ControllerNodeParameters

    def configure(self, params: ControllerNodeParameters) -> None:
        values = self._values = self.parameter_values
        self._law_name = params.control_law
        self._gain_prefix = params.control_law + '.'
        self._joint_names = list(params.joint_names)
        self._active = False
        self._parked_state: bytes | None = None  # lock_step: a state that came while inactive

        pose_sub, twist_sub = self._create_endpoints(params)
        plant = self._plant_name = graph_node_name(self, params.graph_nodes.plant)
        trajectory = graph_node_name(self, params.graph_nodes.trajectory)
        for topic, writer in ((self._state_sub.topic_name, plant),
                              (pose_sub.topic_name, trajectory),
                              (twist_sub.topic_name, trajectory),
                              # another commander of the plant: this node's only
                              (self._command_pub.topic_name, self.get_fully_qualified_name())):
            self.guard.expect(topic, {writer})
        self._gate = MatchGate(self, [self._command_pub, self._force_pub, self._sliding_pub,
                                      self._error_pub], [params.required_subscriber])
        watch_start_parameters(self, 'controller', values, lambda: self._gate.opened,
                               lambda changed: self._gate.require(
                                   [changed['required_subscriber']]))
        self.add_on_set_parameters_callback(self._check_gains)
        self.add_post_set_parameters_callback(self._apply_gains)

        # the run: sample 0 is the first setpoint's stamp, the last follows from path.*
        self._period_ns = period_ns(params.period)
        self._loop = ControllerLoop(
            build.controller(params, build.law_gains(values, params.control_law)), self._period_ns,
            build.sample_count(params.period, build.path(params.path).duration)
            * self._period_ns, self.lock_step, build.evaluation_every(params),
            params.state_timeout_periods * params.period)
        self.counters = self._loop.counters
        self._compute_s: list[float] = []  # s per sample answered, since the last report
        self._cpu = CpuPerPeriod()  # the process's CPU per state answered
        self._events = RateLimitedLog(self.get_logger())
        self.add_diagnostic_task(LOOP_TASK, self._loop_status)
        self._stale_timer = None
        if not self.lock_step:
            # checked twice per timeout, not every period: a 1 kHz Python timer costs about
            # a tenth of a core on its own (bench/loop_costs.py); reported within 1.5 timeouts
            self._stale_timer = self.create_timer(self._loop.state_timeout_s / 2,
                                                  self._check_input, clock=self.steady)
        self.get_logger().info(
            f"{params.control_law} in {params.time_mode}; joint states from "
            f'{self._state_sub.topic_name}, setpoints from {pose_sub.topic_name} and '
            f'{twist_sub.topic_name}, commands on {self._command_pub.topic_name} '
            f'({params.command_interface})')

    def activate(self) -> str | None:
        self._active = True
        return None

    def on_active(self) -> None:
        """lock_step: the joint state that came while inactive is answered now, so that a
        deactivate then activate within the plant's lock_step_timeout is a pause."""
        parked, self._parked_state = self._parked_state, None
        if parked is not None:
            self._on_joint_state(parked)

    def deactivate(self) -> None:
        """Command nothing more until activated again: in real time the plant goes to safe
        torque off (command_timeout_periods); in lock-step it waits for the answer up to
        lock_step_timeout, and an activate within it answers the waiting sample (a pause)."""
        self._active = False

    def _create_endpoints(self, params: ControllerNodeParameters):
        """The per-period publishers and subscriptions, with the layouts their messages are
        written and read with; returns the setpoint subscriptions."""
        qos = self.stream_qos
        interface = params.command_interface
        frame = self._frame = params.frame_id
        # the per-period messages as bytes at their offsets (scara_smc.nodes.wire): the
        # graph's own shapes are read there, any other message is deserialized
        self._state_layout = wire.joint_state(self._joint_names)
        self._pose_layout, self._twist_layout = wire.pose(frame), wire.twist(frame)
        self._force_layout = wire.planar_force(frame)
        self._vector_layout = wire.planar_vector(frame)
        if interface == 'joint_state':
            self._command_pub = self.create_lifecycle_publisher(JointState,
                                                                COMMAND_TOPICS[interface], qos)
            self._command_layout = wire.joint_command(self._joint_names)
        else:
            self._command_pub = self.create_lifecycle_publisher(Float64MultiArray,
                                                                COMMAND_TOPICS[interface], qos)
            self._command_layout = wire.array_command(len(self._joint_names))
        # publishing gated by the lifecycle: nothing goes out while inactive
        self._force_pub = self.create_lifecycle_publisher(WrenchStamped, private(FORCE), qos)
        self._sliding_pub = self.create_lifecycle_publisher(Vector3Stamped,
                                                            private(SLIDING_SURFACE), qos)
        self._error_pub = self.create_lifecycle_publisher(Vector3Stamped,
                                                          private(TRACKING_ERROR), qos)
        self._state_sub = self.create_subscription(JointState, JOINT_STATES,
                                                   self._on_joint_state, qos, raw=True)
        pose_sub = self.create_subscription(PoseStamped, SETPOINT_POSE, self._on_pose, qos,
                                            raw=True)
        twist_sub = self.create_subscription(TwistStamped, SETPOINT_TWIST, self._on_twist, qos,
                                             raw=True)
        return pose_sub, twist_sub

    # --- gains --------------------------------------------------------------------------

    def _check_gains(self, changes):
        return check_parameter_changes('controller', self._values, changes)

    def _apply_gains(self, changes) -> None:
        changed = {p.name: plain(p.value) for p in changes}
        self._values = {**self._values, **changed}
        if any(name.startswith(self._gain_prefix) for name in changed):
            self._loop.law.gains = build.law_gains(self._values, self._law_name)
            self.counters.gain_changes += 1
            self.get_logger().info(f'gains changed: {changed}')

    # --- inputs -------------------------------------------------------------------------

    def _on_pose(self, raw: bytes) -> None:
        self._on_setpoint(raw, self._pose_layout, lambda msg: msg.pose.position,
                          SetpointBuffer.add_position)

    def _on_twist(self, raw: bytes) -> None:
        self._on_setpoint(raw, self._twist_layout, lambda msg: msg.twist.linear,
                          SetpointBuffer.add_velocity)

    def _on_setpoint(self, raw: bytes, layout: wire.MessageLayout, vector, add) -> None:
        """A setpoint message (``vector(msg)``: its x and y) into the buffer by ``add``."""
        if (fast := layout.decode(raw)) is not None:  # the trajectory's shape, in our frame
            self._add_setpoint(add, self._frame, *fast)
            return
        msg = deserialize_message(raw, layout.msg_type)
        value = vector(msg)
        self._add_setpoint(add, msg.header.frame_id, to_ns(msg.header.stamp), value.x, value.y)

    def _add_setpoint(self, add, frame_id: str, stamp: int, x: float, y: float) -> None:
        try:
            value = checked_setpoint(frame_id, self._frame, x, y)
        except MessageError as error:
            self.counters.rejected_setpoints += 1
            self._reject('setpoint', error)
            return
        outcome = self._loop.on_setpoint(add, stamp, value)
        if outcome is not None:  # the waiting state's setpoint came
            self._act(outcome, time.perf_counter())

    def _reject(self, what: str, error: Exception | str) -> None:
        """Log a rejected message (counted by the caller) at most once a second per kind."""
        self._events('warning', what, f'{what} rejected: {error}')

    def _check_input(self) -> None:
        """real_time: report stale joint states (the law runs only in answer to a state)."""
        if self._loop.went_stale(time.monotonic()):
            self._events('warning', 'stale', f'no joint state for '
                         f'{self._loop.state_timeout_s * 1e3:.0f} ms: input stale, not '
                         'commanding')
            self.publish_diagnostics()

    def respond_to_intruder(self) -> str:
        self.counters.intruder_events += 1
        return 'not commanding'

    def _refused_as_answered(self, outcome: StateOutcome) -> None:
        """A joint state stamped at or before the last one answered (REPEATED, OLDER): from a
        second plant (maybe under the plant's name) when the stamp repeats, or when it is
        older while the graph shows more than one writer of the plant's name (one plant
        publishes a sample once and in order); then nothing more is commanded and the graph
        check names the writers. Else it is rejected and counted."""
        topic = self._state_sub.topic_name
        if outcome.verdict is Verdict.REPEATED:
            evidence = outcome.detail
        elif self.guard.writers(topic).get(self._plant_name, 0) > 1:
            evidence = (f'a joint state stamped {outcome.stamp_ns} ns, before the last one '
                        f'answered ({self._loop.previous_stamp} ns)')
        else:
            self.counters.rejected_states += 1
            self._reject('joint state', outcome.detail)
            return
        self.intruded = True
        self.guard.second_writer(topic, evidence)

    def _second_commander(self, stamp_ns: int) -> None:
        """lock_step: a joint state beyond the sample after the last one answered. One plant
        publishes sample k + 1 only once this controller has answered sample k, so another
        node answers the plant (maybe under this controller's name). Nothing more is
        commanded; the graph check names the writers of the commands."""
        self.intruded = True
        last = self._loop.previous_stamp
        answered = 'none yet' if last is None else f't = {last * 1e-9:.3f} s'
        self.guard.second_writer(self._command_pub.topic_name,
                                  f'a joint state for t = {stamp_ns * 1e-9:.3f} s came before '
                                  f'this controller answered the one before it (answered: '
                                  f'{answered})')

    def respond_to_runaway(self) -> str:
        return 'not commanding'  # the plant goes to safe torque off

    def _read_state(self, raw: bytes) -> tuple[int, tuple, tuple]:
        """(stamp ns, q, qd) of a joint state in joint_names order; MessageError if
        unusable."""
        if (fast := self._state_layout.decode(raw)) is not None:  # the plant's own shape
            stamp, q, qd, _ = fast
            return stamp, finite_values(q, 'position'), finite_values(qd, 'velocity')
        msg = deserialize_message(raw, JointState)
        return (to_ns(msg.header.stamp),
                ordered_joint_values(msg.name, msg.position, self._joint_names, 'position'),
                ordered_joint_values(msg.name, msg.velocity, self._joint_names, 'velocity'))

    def _on_joint_state(self, raw: bytes) -> None:
        if self.intruded or self.runaway:  # untrusted inputs, or lost real time
            self.counters.ignored_states += 1
            return
        if not self._active:  # deactivated
            self.counters.inactive_states += 1
            if self.lock_step:  # the plant waits for it: answered on activate
                self._parked_state = raw
            return
        if self._loop.arrived(time.monotonic()):
            self._events('info', 'fresh', 'joint states are back: commanding')
        if not self._gate.is_open():  # first state: wait until every reader is matched
            self._gate.when_open(lambda: self._on_joint_state(raw))
            return
        try:
            stamp, q, qd = self._read_state(raw)
        except MessageError as error:
            self.counters.rejected_states += 1
            self._reject('joint state', error)
            return
        started = time.perf_counter()
        try:
            outcome = self._loop.on_state(stamp, q, qd)
        except LawFailure as error:  # no command from it: the plant goes safe by itself
            self.abort(f'{error} (the joint state stamped {stamp} ns); no command sent, '
                       'the controller stops')
            return
        self._act(outcome, started)

    def _act(self, outcome: StateOutcome, started: float) -> None:
        """Publish the loop's answer to a joint state, or act on its refusal."""
        verdict = outcome.verdict
        if verdict is Verdict.BEYOND_NEXT:  # another node answered the plant
            self._second_commander(outcome.stamp_ns)
        elif verdict in (Verdict.REPEATED, Verdict.OLDER):
            self._refused_as_answered(outcome)
        elif verdict is Verdict.AHEAD:
            self.counters.rejected_states += 1
            self._reject('joint state', outcome.detail)
        elif outcome.answer is not None:
            self._publish_answer(outcome.answer, started)

    # --- the law's answer ---------------------------------------------------------------

    def _publish_answer(self, answer: Answer, started: float) -> None:
        stamp_ns, out = answer.stamp_ns, answer.output
        self._command_pub.publish(self._command_layout.encode(stamp_ns, out.torque))
        if answer.evaluate:
            self._publish_evaluation(stamp_ns, out)
        self._compute_s.append(time.perf_counter() - started)
        self._cpu.mark(answer.periods)
        if answer.completes:
            if self._stale_timer is not None:  # nothing more to watch: an idle node is idle
                self._stale_timer.cancel()
            self.get_logger().info(f'experiment complete: {self.counters.samples} samples '
                                   'answered')
            self.publish_diagnostics()

    def _publish_evaluation(self, stamp_ns: int, out) -> None:
        self._force_pub.publish(self._force_layout.encode(stamp_ns, *out.force))
        self._sliding_pub.publish(self._vector_layout.encode(stamp_ns, *out.sliding))
        self._error_pub.publish(self._vector_layout.encode(stamp_ns, *out.error))

    def _loop_status(self) -> Status:
        self._events.flush()
        stats: dict[str, Any] = self.counters.as_dict()
        if self._compute_s:
            stats['compute_mean_us'] = 1e6 * sum(self._compute_s) / len(self._compute_s)
            stats['compute_max_us'] = 1e6 * max(self._compute_s)
            self._compute_s = self._compute_s[-1:]
        stats.update({name: str(self._values[name]) for name in self._values
                      if name.startswith(self._gain_prefix)})
        stats['error_max_m'] = self._loop.error_max
        stats.update(self._cpu.figures())
        stale, complete = self._loop.stale, self._loop.complete
        stats['input_stale'] = stale
        stats['finished'] = complete
        rejected = stats['rejected_states'] or stats['rejected_setpoints']
        level = ERROR if stale else WARN if rejected else OK
        message = ('input stale: no joint states' if stale
                   else f'{self._law_name}: complete' if complete
                   else f'{self._law_name}: inactive' if not self._active
                   else self._law_name)
        return level, message, stats


def main(args=None) -> int:
    return run_nodes([ControllerNode], args)


if __name__ == '__main__':
    raise SystemExit(main())
