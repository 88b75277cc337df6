"""trajectory: the straight-line Cartesian reference, published ahead of the clock.

Publishes
  setpoint/pose (geometry_msgs/PoseStamped)     desired tip position, z = 0, identity
                                                orientation, frame ``frame_id``
  setpoint/twist (geometry_msgs/TwistStamped)   desired tip velocity, same stamp
  ~/markers (visualization_msgs/MarkerArray)    the desired point, every marker_period_samples
  ~/path_markers (visualization_msgs/MarkerArray)  the path, once (transient local)
Subscribes
  /clock (rosgraph_msgs/Clock)                  lock_step: on clock k, publish up to sample
                                                k + lookahead_samples (the plant publishes
                                                clock on every clock_period_samples-th)
  <plant>/run_start (builtin_interfaces/Time)   real_time: t0, the stamp of sample 0, which
                                                the plant announces ahead of it (latched)
  joint_states (sensor_msgs/JointState)         real_time: a plant that announces no t0: the
                                                first state fixes it

Sample k is stamped k T (lock_step) or t0 + k T (real_time) and carries the path at t = k T,
so the controller can pair each joint state with the setpoint of its own stamp. In real
time the node wakes every setpoint_batch_samples periods on a deadline clock locked to the
plant's (from t0), setpoint_phase of a period after the plant's deadline,
and publishes up to lookahead_samples ahead: the batch reaches the controller in the slack
after its command, never in front of a joint state, and the node wakes far less than once
per period. The first setpoints go out as soon as t0 is known: with the plant's
start_lead_periods, before sample 0, so that the controller has setpoint 0 when it comes.
"""
from __future__ import annotations

import time
from typing import Any

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from scara_smc.core.setup import sample_time
from scara_smc.names import (
    CLOCK,
    JOINT_STATES,
    RUN_START,
    SETPOINT_POSE,
    SETPOINT_TWIST,
    SETPOINTS_TASK,
    TRAJECTORY_MARKERS,
    TRAJECTORY_PATH_MARKERS,
    of_node,
    private,
)
from scara_smc.nodes import wire
from scara_smc.nodes.diagnostics import OK
from scara_smc.nodes.graph import MatchGate, graph_node_name
from scara_smc.nodes.markers import desired_point_markers, path_markers
from scara_smc.nodes.messages import to_ns, to_time
from scara_smc.nodes.process_node import ProcessNode, Status
from scara_smc.nodes.qos import LATCHED_QOS, MARKER_QOS
from scara_smc.nodes.ros_parameters import (
    watch_start_parameters,
)
from scara_smc.nodes.runtime import run_nodes
from scara_smc.params import build
from scara_smc.params.node_parameters import TrajectoryNodeParameters
from scara_smc.rt.loop_statistics import CpuPerPeriod
from scara_smc.rt.realtime import DeadlineClock, catch_up_spent, period_ns


class TrajectoryNode(ProcessNode):
    """Publishes the path's position and velocity references sample by sample (lifecycle:
    see scara_smc.nodes.process_node; it activates itself once configured, and while
    inactive it publishes nothing)."""

    kind = default_name = 'trajectory'
    parameter_class = TrajectoryNodeParameters

    def configure(self, params: TrajectoryNodeParameters) -> None:
        values = self.parameter_values
        self._path = build.path(params.path)
        self._period = params.period
        self._period_ns = period_ns(self._period)
        self._last_sample = build.sample_count(self._period, self._path.duration)
        self._lookahead = params.lookahead_samples
        self._active = False

        qos = self.stream_qos
        # publishing gated by the lifecycle: nothing goes out while inactive
        self._pose_pub = self.create_lifecycle_publisher(PoseStamped, SETPOINT_POSE, qos)
        self._twist_pub = self.create_lifecycle_publisher(TwistStamped, SETPOINT_TWIST, qos)
        self._marker_pub = self.create_publisher(MarkerArray, private(TRAJECTORY_MARKERS),
                                                 MARKER_QOS)
        # the path, once: latched like /robot_description, for a viewer that comes late
        self._path_marker_pub = self.create_publisher(
            MarkerArray, private(TRAJECTORY_PATH_MARKERS), LATCHED_QOS)
        self._marker_every = params.marker_period_samples
        self._frame = params.frame_id
        # published as bytes at the messages' offsets (scara_smc.nodes.wire)
        self._pose_layout = wire.pose(params.frame_id)
        self._twist_layout = wire.twist(params.frame_id)
        self._next = 0  # next sample to publish
        self._target = -1  # last sample asked for
        # the controller by name: the plant starts once it sees the controller subscribed,
        # which says nothing of whether this node has discovered that reader (a volatile
        # first setpoint sent before would be lost, and the plant would wait for a command)
        controller = graph_node_name(self, params.graph_nodes.controller)
        self._gate = MatchGate(self, [self._pose_pub, self._twist_pub],
                               [params.required_subscriber, controller],
                               optional=[self._marker_pub, self._path_marker_pub])
        watch_start_parameters(self, 'trajectory', values, lambda: self._gate.opened,
                               lambda changed: self._gate.require(
                                   [changed['required_subscriber'], controller]))
        self._origin_ns = 0  # stamp of sample 0, ns (real_time: the wall clock)
        self._batch = params.setpoint_batch_samples
        # real_time: of each batch's time, at most this for a stall's backlog (catch_up_share)
        self._catch_up_ns = round(params.catch_up_share * self._batch * self._period_ns)
        # monotonic, ns: the start of the batch whose catch-up is bounded; None: no bound
        self._batch_started_ns: int | None = None
        self._catch_up_batches = 0  # batches that left setpoints due for the next ones
        self._phase_ns = round(params.setpoint_phase * self._period_ns)
        self._monotonic_origin_ns = 0  # sample 0 on CLOCK_MONOTONIC
        # real_time: where t0 came from; how long before sample 0 setpoint 0 left (ms)
        self._start_source = ''
        self._start_ahead_ms: float | None = None
        # real_time: the clock the runtime paces the batches on, once t0 is known
        self.deadline_clock = None
        plant = graph_node_name(self, params.graph_nodes.plant)
        if self.lock_step:
            self._start_subs = [self.create_subscription(Clock, CLOCK, self._on_clock, qos)]
        else:  # t0: announced by the plant, else (another plant) the first state's stamp
            self._start_subs = [
                self.create_subscription(Time, of_node(plant, RUN_START), self._on_run_start,
                                         LATCHED_QOS),
                self.create_subscription(
                    JointState, JOINT_STATES, self._on_first_state,
                    QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))]
        for subscription in self._start_subs:
            self.guard.expect(subscription.topic_name, {plant})
        self._cpu = CpuPerPeriod()  # real_time: the process's CPU per period, per batch
        self.add_diagnostic_task(SETPOINTS_TASK, self._setpoints_status)
        self.get_logger().info(
            f"{params.time_mode}: {self._last_sample + 1} setpoints on "
            f'{self._pose_pub.topic_name} and {self._twist_pub.topic_name}, '
            f'{self._lookahead} samples ahead'
            + ('' if self.lock_step else f', in batches of {self._batch}'))

    def activate(self) -> str | None:
        self._active = True
        if self._target >= 0:  # what was asked for while inactive
            self._gate.when_open(self._publish_pending)
        return None

    def deactivate(self) -> None:
        """Publish nothing until activated again."""
        self._active = False

    def respond_to_intruder(self) -> str:
        self.deadline_clock = None
        return 'no more setpoints'

    def respond_to_runaway(self) -> str:
        return ''  # the setpoints go on, at normal priority

    def publish_through(self, sample: int) -> None:
        """Publish every sample up to ``sample`` (bounded by the end of the experiment).

        Nothing goes out before every subscriber is matched (MatchGate): in lock-step the
        controller simply waits for its first setpoint meanwhile.
        """
        if self.intruded:  # the clock may be forged: publish nothing more
            return
        self._target = max(self._target, sample)
        if self._active:
            self._gate.when_open(self._publish_pending)

    def _publish_pending(self) -> None:
        last = min(self._target, self._last_sample)
        first = self._next
        markers = []  # (sample, desired position, stamp): drawn after the batch's setpoints
        while self._next <= last:
            if self._batch_started_ns is not None and catch_up_spent(
                    self._next - first, self._batch, self._batch_started_ns, self._catch_up_ns):
                self._catch_up_batches += 1  # the rest at the next batch
                break
            k = self._next
            setpoint = self._path.sample(sample_time(k, self._period))
            stamp_ns = self._origin_ns + k * self._period_ns
            self._pose_pub.publish(self._pose_layout.encode(stamp_ns, *setpoint.position))
            self._twist_pub.publish(self._twist_layout.encode(stamp_ns, *setpoint.velocity))
            if self._marker_every and k % self._marker_every == 0:
                markers.append((k, setpoint.position, stamp_ns))
            self._next += 1
        if first == 0 and self._next and not self.lock_step:  # setpoint 0 is out
            self._start_ahead_ms = ahead = (self._origin_ns - time.time_ns()) * 1e-6
            if ahead > 0:
                self.get_logger().info(f't0 {self._start_source}: setpoint 0 left '
                                       f'{ahead:.1f} ms before sample 0')
            else:  # the first samples come without a setpoint: the plant's safe torque off
                self.get_logger().warning(
                    f't0 {self._start_source}: setpoint 0 left {-ahead:.1f} ms after sample 0 '
                    "(the plant's start_lead_periods did not cover this node's start)")
        # the markers are for the eye, the setpoints for the loop: the first batch's path
        # (thousands of points) would otherwise delay sample 0's setpoint by milliseconds
        for k, position, stamp_ns in markers:
            if k == 0:
                self._path_marker_pub.publish(path_markers(self._path_points(), self._frame,
                                                           to_time(stamp_ns)))
            self._marker_pub.publish(desired_point_markers(position, self._frame,
                                                           to_time(stamp_ns)))
        if first <= self._last_sample < self._next:  # the last setpoint is out: say so now
            self.publish_diagnostics()

    def _path_points(self) -> list:
        """The path drawn: its position every marker period."""
        every = self._marker_every
        return [self._path.sample(sample_time(k, self._period)).position
                for k in range(0, self._last_sample + 1, every)]

    def _on_clock(self, msg: Clock) -> None:
        self.publish_through(to_ns(msg.clock) // self._period_ns + self._lookahead)

    def _on_run_start(self, msg: Time) -> None:
        self._start_at(to_ns(msg), 'announced by the plant')

    def _on_first_state(self, msg: JointState) -> None:
        self._start_at(to_ns(msg.header.stamp), 'the first joint state\'s stamp')

    def _start_at(self, origin_ns: int, source: str) -> None:
        """Real time: sample 0 is stamped ``origin_ns`` (wall clock; ahead of now when the
        plant announced it): publish the first setpoints, and pace the batches from it."""
        if self.deadline_clock is not None:
            return
        self._origin_ns = origin_ns
        self._start_source = source
        for subscription in self._start_subs:
            self.destroy_subscription(subscription)
        self._start_subs = []
        # the same instant on the monotonic clock the plant's deadlines are on
        self._monotonic_origin_ns = time.monotonic_ns() - (time.time_ns() - self._origin_ns)
        clock = DeadlineClock(self._batch * self._period_ns, spin_margin_ns=0)
        clock.start(self._monotonic_origin_ns + self._phase_ns)
        self.publish_through(self._lookahead)
        self.deadline_clock = clock

    def on_deadline(self, now_ns: int) -> None:
        """A batch (called by the runtime): publish up to lookahead_samples ahead of now."""
        if self.deadline_clock is None:  # (the runtime calls it only while it runs)
            return
        _, skipped = self.deadline_clock.advance(now_ns)
        self._cpu.mark((skipped + 1) * self._batch)
        self._batch_started_ns = now_ns  # a backlog: over several batches
        try:
            self.publish_through((now_ns - self._monotonic_origin_ns) // self._period_ns
                                 + self._lookahead)
        finally:
            self._batch_started_ns = None
        if self._next > self._last_sample:
            self.deadline_clock = None

    def _setpoints_status(self) -> Status:
        stats: dict[str, Any] = dict(published=self._next, last_sample=self._last_sample,
                                     lookahead_samples=self._lookahead,
                                     catch_up_batches=self._catch_up_batches)
        if self._start_ahead_ms is not None:
            stats['start_ahead_ms'] = round(self._start_ahead_ms, 3)
        stats.update(self._cpu.figures())
        done = self._next > self._last_sample
        return OK, 'complete' if done else 'running' if self._active else 'inactive', stats


def main(args=None) -> int:
    return run_nodes([TrajectoryNode], args)


if __name__ == '__main__':
    raise SystemExit(main())
