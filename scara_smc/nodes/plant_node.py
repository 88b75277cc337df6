"""plant: the simulated arm, its amplifiers and its encoders.

Publishes (every period)
  /clock (rosgraph_msgs/Clock)                        lock_step only: simulated time, on
                                                      every clock_period_samples-th sample
  joint_states (sensor_msgs/JointState)               encoder angles, backward-difference
                                                      velocities, effort = torque applied
                                                      over the period just ended
  plant/true_joint_states (sensor_msgs/JointState)    unquantised state, for evaluation only
                                                      (every evaluation_period_samples-th)
  /diagnostics (diagnostic_msgs/DiagnosticArray)      loop statistics, every
                                                      diagnostics_period seconds
Subscribes
  joint_commands (sensor_msgs/JointState, effort)     command_interface: joint_state
  effort_controller/commands (std_msgs/Float64MultiArray)   command_interface: float64_multi_array
Services
  ~/start (std_srvs/Trigger)                          start the experiment (autostart: false)

In real time, no valid command for command_timeout_periods periods sets the torque to zero
(safe torque off, reported on /diagnostics) until commands come back.
"""
from __future__ import annotations

import collections
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from scara_smc import build
from scara_smc.core import dynamics
from scara_smc.core.encoder import JointEncoders
from scara_smc.nodes.common import (
    CLOCK, COMMAND_TOPICS, DIAGNOSTICS, DIAGNOSTICS_QOS, ERROR, JOINT_STATES, OK, MatchGate,
    SETPOINT_POSE, SETPOINT_TWIST, TRUE_JOINT_STATES, WARN, MessageError, RateLimitedLog,
    apply_time_mode, declare_node_parameters, diagnostic_array, ordered_joint_values,
    period_ns, run_nodes, steady_clock, stream_qos, to_ns, to_time)

# How often the plant looks at the graph while waiting to start, and at the lock-step
# watchdog, in seconds of wall time.
_POLL_INTERVAL = 0.02
# Latency and period statistics are taken over the last this many samples (memory stays flat).
_STATISTICS_WINDOW = 100_000


class PlantNode(Node):
    """The arm integrated period by period under the last torque command."""

    default_name = 'plant'

    def __init__(self, **kwargs) -> None:
        super().__init__(self.default_name, **kwargs)
        values = declare_node_parameters(self, 'plant')
        self._plant = build.plant_parameters(values)
        self._state = build.initial_state(values)
        self._period = values['period']
        self._period_ns = period_ns(self._period)
        self._last_sample = build.sample_count(self._period, build.path(values).duration)
        self._encoders = JointEncoders(build.encoder(values), self._period, self._state.q)
        self._disturbance = build.tip_disturbance(values)
        self._delay = build.measurement_delay(values)
        self._joint_names = list(values['joint_names'])
        self._lock_step = values['time_mode'] == 'lock_step'
        self._timeout = values['lock_step_timeout']
        self._settle = values['start_settle_time']
        self._late_tolerance = values['late_period_tolerance'] * self._period
        self._evaluation_every = values['evaluation_period_samples']
        self._clock_every = values['clock_period_samples']
        apply_time_mode(self, values['time_mode'])
        self.exit_code = 0

        qos = stream_qos(values['time_mode'])
        self._state_pub = self.create_publisher(JointState, JOINT_STATES, qos)
        self._true_pub = self.create_publisher(JointState, TRUE_JOINT_STATES, qos)
        self._clock_pub = self.create_publisher(Clock, CLOCK, qos) if self._lock_step else None
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS, DIAGNOSTICS_QOS)
        interface = values['command_interface']
        if interface == 'joint_state':
            self._command_sub = self.create_subscription(
                JointState, COMMAND_TOPICS[interface], self._on_joint_state_command, qos)
        else:
            self._command_sub = self.create_subscription(
                Float64MultiArray, COMMAND_TOPICS[interface], self._on_array_command, qos)
        self.create_service(Trigger, '~/start', self._on_start_request)
        writers = [p for p in (self._state_pub, self._true_pub, self._clock_pub) if p]
        self._gate = MatchGate(self, writers, values['required_subscriber'])

        self._steady = steady_clock()
        self._sample = -1  # index of the last published sample; -1 before start
        self._started = False
        self._applied = (0.0, 0.0)
        self._held_command = (0.0, 0.0)
        self._awaiting_stamp: int | None = None
        self._published_at = 0.0
        self._finished = False
        self._ready_since: float | None = None
        self._stats = dict(commands=0, rejected_commands=0, stale_commands=0,
                           saturated_samples=0, late_periods=0, answered_in_time=0,
                           late_commands=0, torque_off_periods=0, torque_off_events=0)
        self._held_stamp = -1
        self._torque_off = False
        # counted in the plant's own periods, not in wall time: a stall of the whole process
        # (the host descheduling it) delays plant and controller alike and is no fault of
        # the controller's; a controller that is gone lets the plant's periods run on
        self._periods_without_command = 0
        self._command_timeout_periods = values['command_timeout_periods']
        self._latencies: collections.deque[float] = collections.deque(maxlen=_STATISTICS_WINDOW)
        self._intervals: collections.deque[float] = collections.deque(maxlen=_STATISTICS_WINDOW)
        self._events = RateLimitedLog(self.get_logger())
        self._state_msg = JointState(name=self._joint_names)
        self._true_msg = JointState(name=self._joint_names)
        self._loop_timer = None
        self._start_timer = (self.create_timer(_POLL_INTERVAL, self._check_autostart,
                                               clock=self._steady)
                             if values['autostart'] else None)
        self._watchdog = (self.create_timer(_POLL_INTERVAL, self._check_watchdog,
                                            clock=self._steady) if self._lock_step else None)
        self.create_timer(values['diagnostics_period'], self._publish_diagnostics,
                          clock=self._steady)
        self.get_logger().info(
            f"{values['time_mode']}: {self._last_sample + 1} samples of {self._period * 1e3:g} ms; "
            f"commands on {COMMAND_TOPICS[interface]} ({interface}); "
            + ('autostart' if values['autostart'] else 'waiting for ~/start'))

    # --- starting -----------------------------------------------------------------------

    def graph_connected(self) -> bool:
        """True once the controller and the trajectory generator are matched."""
        return (self._command_sub.get_publisher_count() >= 1
                and self._state_pub.get_subscription_count() >= 1
                and all(self.count_publishers(t) >= 1 and self.count_subscribers(t) >= 1
                        for t in (SETPOINT_POSE, SETPOINT_TWIST)))

    def _check_autostart(self) -> None:
        if self._started or not self.graph_connected():
            self._ready_since = None
            return
        now = time.monotonic()
        if self._ready_since is None:
            self._ready_since = now
        if now - self._ready_since >= self._settle:
            self._start_timer.cancel()
            self._begin()

    def _on_start_request(self, request, response):
        if self._started:
            response.success, response.message = False, 'already started'
        elif not self.graph_connected():
            response.success = False
            response.message = 'not connected yet: controller or trajectory not matched'
        else:
            if self._start_timer is not None:
                self._start_timer.cancel()
            self._begin()
            response.success, response.message = True, 'started'
        return response

    def _begin(self) -> None:
        self._started = True
        self._gate.when_open(self._first_sample)

    def _first_sample(self) -> None:
        self.get_logger().info('starting the experiment')
        self._started_at = time.monotonic()
        self._publish_sample()
        if not self._lock_step:
            self._last_tick = self._started_at
            self._loop_timer = self.create_timer(self._period, self._on_tick, clock=self._steady)

    # --- one sample ---------------------------------------------------------------------

    def _publish_sample(self, elapsed: float | None = None) -> None:
        """Read the encoders and publish sample k = self._sample + 1.

        ``elapsed``: real time since the previous sample (real_time mode), s.
        """
        self._sample += 1
        if self._lock_step:
            stamp = to_time(self._sample * self._period_ns)
            if self._sample % self._clock_every == 0:
                self._clock_pub.publish(Clock(clock=stamp))
        else:
            stamp = self.get_clock().now().to_msg()
        q_measured, qd_measured = self._delay.push(self._encoders.read(self._state.q, elapsed))
        msg = self._state_msg
        msg.header.stamp = stamp
        msg.position, msg.velocity, msg.effort = q_measured, qd_measured, self._applied
        self._awaiting_stamp = to_ns(stamp)
        self._published_at = time.monotonic()
        self._state_pub.publish(msg)
        if self._sample % self._evaluation_every == 0:
            true = self._true_msg
            true.header.stamp = stamp
            true.position, true.velocity, true.effort = self._state.q, self._state.qd, self._applied
            self._true_pub.publish(true)

    def _advance(self, torque, duration: float) -> None:
        """Integrate over the period that starts at the last published sample."""
        t = (self._sample * self._period if self._lock_step
             else time.monotonic() - self._started_at - duration)
        plant = self._disturbance.acting_on(self._plant, t)
        self._state, self._applied = dynamics.step(plant, self._state, torque, duration)
        if self._applied != tuple(torque):
            self._stats['saturated_samples'] += 1

    def _finish(self) -> None:
        self._finished = True
        self._awaiting_stamp = None
        if self._loop_timer is not None:
            self._loop_timer.cancel()
        self.get_logger().info(f'experiment complete: {self._sample + 1} samples')
        self._publish_diagnostics()

    # --- commands -----------------------------------------------------------------------

    def _on_joint_state_command(self, msg: JointState) -> None:
        try:
            torque = ordered_joint_values(msg.name, msg.effort, self._joint_names, 'effort')
        except MessageError as error:
            self._reject(str(error))
            return
        self._on_command(torque, to_ns(msg.header.stamp))

    def _on_array_command(self, msg: Float64MultiArray) -> None:
        try:
            if len(msg.data) != len(self._joint_names):
                raise MessageError(f'{len(msg.data)} values for {len(self._joint_names)} joints')
            torque = ordered_joint_values(self._joint_names, msg.data, self._joint_names,
                                          'effort')
        except MessageError as error:
            self._reject(str(error))
            return
        self._on_command(torque, None)

    def _reject(self, reason: str) -> None:
        self._stats['rejected_commands'] += 1
        self._events('warning', 'rejected', f'command rejected: {reason}')

    def _on_command(self, torque, stamp: int | None) -> None:
        """A command answering the sample stamped ``stamp`` (None: the latest sample)."""
        if self._finished or self._sample < 0:
            return
        if self._lock_step:
            if stamp is not None and stamp != self._awaiting_stamp:
                self._stats['stale_commands'] += 1
                return
            self._stats['commands'] += 1
            self._latencies.append(time.monotonic() - self._published_at)
            if self._sample == self._last_sample:
                self._finish()
                return
            self._advance(torque, self._period)
            self._publish_sample()
            return
        # real_time: the newest command is held until the next one, even when it answers an
        # older sample than the last published (it is late, but still the freshest torque)
        if stamp is not None and stamp <= self._held_stamp:
            self._stats['stale_commands'] += 1
            return
        self._stats['commands'] += 1
        self._held_command = torque
        self._periods_without_command = 0
        if self._torque_off:
            self._torque_off = False
            self._events('info', 'torque_on', 'commands are back: torque on')
        if stamp is None or stamp == self._awaiting_stamp:
            self._latencies.append(time.monotonic() - self._published_at)
            self._stats['answered_in_time'] += 1
        else:
            self._stats['late_commands'] += 1
        self._held_stamp = stamp if stamp is not None else self._held_stamp
        self._awaiting_stamp = None  # one answer per sample

    # --- real-time loop -----------------------------------------------------------------

    def _on_tick(self) -> None:
        now = time.monotonic()
        interval = now - self._last_tick
        self._last_tick = now
        self._intervals.append(interval)
        if interval - self._period > self._late_tolerance:
            self._stats['late_periods'] += 1
        if self._sample == self._last_sample:
            self._finish()
            return
        self._periods_without_command += 1
        if (self._periods_without_command > self._command_timeout_periods
                and not self._torque_off):
            self._torque_off = True
            self._held_command = (0.0, 0.0)
            self._stats['torque_off_events'] += 1
            self._events('warning', 'torque_off',
                         f'no valid command for {self._command_timeout_periods} periods '
                         '(command_timeout_periods): safe torque off')
        if self._torque_off:
            self._stats['torque_off_periods'] += 1
        self._advance(self._held_command, interval)
        self._publish_sample(interval)

    # --- watchdog and diagnostics -------------------------------------------------------

    def _check_watchdog(self) -> None:
        if self._awaiting_stamp is None or self._finished or self._sample < 0:
            return
        waited = time.monotonic() - self._published_at
        if waited > self._timeout:
            t = self._sample * self._period
            message = (f'no command for sample {self._sample} (t = {t:.3f}'
                       f' s) within lock_step_timeout = {self._timeout:g} s: is the controller '
                       'running and publishing on ' + self._command_sub.topic_name + '?')
            self.get_logger().error(message)
            self._publish_diagnostics(ERROR, message)
            self.exit_code = 1
            self._finished = True
            rclpy.try_shutdown(context=self.context)

    def loop_statistics(self) -> dict:
        """Counters and timing of the loop so far (also published on /diagnostics)."""
        values = dict(self._stats, sample=self._sample, last_sample=self._last_sample,
                      finished=self._finished)
        if self._latencies:
            lat = np.array(self._latencies) * 1e6
            values.update(latency_p50_us=float(np.percentile(lat, 50)),
                          latency_p99_us=float(np.percentile(lat, 99)),
                          latency_max_us=float(lat.max()))
        if self._intervals:
            iv = np.array(self._intervals) * 1e6
            values.update(period_mean_us=float(iv.mean()), period_std_us=float(iv.std()),
                          period_max_us=float(iv.max()))
            ticks = self._sample
            values['in_time_share'] = self._stats['answered_in_time'] / max(ticks, 1)
        return values

    def _publish_diagnostics(self, level=None, message: str | None = None) -> None:
        stats = self.loop_statistics()
        if level is None:
            level = WARN if (stats['rejected_commands'] or stats['late_periods']
                             or self._torque_off) else OK
            message = ('complete' if self._finished else 'waiting to start'
                       if self._sample < 0 else 'safe torque off: no commands'
                       if self._torque_off else 'running')
        stats['torque_off'] = self._torque_off
        stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(diagnostic_array(stamp, [('plant: loop', level, message, stats)]))


def main(args=None) -> int:
    return run_nodes([PlantNode], args)


if __name__ == '__main__':
    raise SystemExit(main())
