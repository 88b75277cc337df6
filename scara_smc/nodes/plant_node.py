"""plant: the simulated arm, its amplifiers and its encoders.

Publishes (every period)
  /clock (rosgraph_msgs/Clock)                        lock_step only: simulated time, on
                                                      every clock_period_samples-th sample
  joint_states (sensor_msgs/JointState)               encoder angles, backward-difference
                                                      velocities, effort = torque applied
                                                      over the period just ended
  ~/true_joint_states (sensor_msgs/JointState)        unquantised state, for evaluation only
                                                      (evaluation_period_samples.*)
  /diagnostics (diagnostic_msgs/DiagnosticArray)      loop statistics, every
                                                      diagnostics_period seconds
Publishes (latched)
  robot_description (std_msgs/String)                 the URDF, at start
  ~/run_complete (std_msgs/UInt64)                    samples published, after the last
  ~/run_start (builtin_interfaces/Time)               real_time: the stamp t0 of sample 0,
                                                      start_lead_periods ahead of it
Subscribes
  joint_commands (sensor_msgs/JointState, effort)     command_interface: joint_state
  effort_controller/commands (std_msgs/Float64MultiArray)   command_interface: float64_multi_array
Services
  ~/start (std_srvs/Trigger)                          start the experiment (autostart: false)
  ~/change_state, ~/get_state, ...                    lifecycle (scara_smc.nodes.process_node):
                                                      activate starts the experiment

Which command drives the arm, when it is integrated, safe torque off and the counters are
scara_smc.rt.plant_loop's PlantLoop (no ROS); this node turns messages into its calls and
publishes what they return. Real time: the periods run on absolute deadlines k T of
CLOCK_MONOTONIC from sample 0 (realtime.DeadlineClock, paced by the runtime), stamped
t0 + k T on the wall clock; sample 0 comes start_lead_periods after the start, t0 announced
on ~/run_start at once. At a deadline the node publishes the joint state first; the
true state, statistics and diagnostics follow in the slack.
"""
from __future__ import annotations

import time

import rclpy
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message
from rclpy.subscription import Subscription
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String, UInt64
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from scara_smc.core.description import link_points
from scara_smc.names import (
    ALREADY_STARTED,
    CLOCK,
    COMMAND_TOPICS,
    JOINT_STATES,
    LOOP_TASK,
    PLANT_MARKERS,
    RECORDER_PROGRESS,
    ROBOT_DESCRIPTION,
    RUN_COMPLETE,
    RUN_START,
    SETPOINT_POSE,
    SETPOINT_TWIST,
    TRUE_JOINT_STATES,
    private,
)
from scara_smc.nodes import wire
from scara_smc.nodes.diagnostics import (
    OK,
    WARN,
    RateLimitedLog,
)
from scara_smc.nodes.graph import (
    MatchGate,
    endpoint_node_names,
    graph_node_name,
)
from scara_smc.nodes.markers import arm_markers
from scara_smc.nodes.messages import (
    MessageError,
    finite_values,
    ordered_joint_values,
    to_ns,
    to_time,
)
from scara_smc.nodes.process_node import SUCCESS, ProcessNode, Status
from scara_smc.nodes.qos import (
    LATCHED_QOS,
    MARKER_QOS,
    PROGRESS_QOS,
    RECORDER_MAX_LAG,
)
from scara_smc.nodes.ros_parameters import (
    watch_start_parameters,
)
from scara_smc.nodes.runtime import run_nodes
from scara_smc.params import build
from scara_smc.params.node_parameters import PlantNodeParameters
from scara_smc.rt.plant_loop import Command, PlantLoop
from scara_smc.rt.realtime import DeadlineClock

# How often the plant looks at the graph while waiting to start, and at the lock-step
# watchdog, in seconds of wall time.
_POLL_INTERVAL = 0.02
# real_time: diagnostics go out in a period's slack only when at least this many times what
# the last publish took is left before the next deadline's guard band (else at the next
# deadline, after its sample: a publish begun late would make the plant wake late)
_DIAGNOSTICS_SLACK_FACTOR = 2


class PlantNode(ProcessNode):
    """The arm integrated period by period under the last torque command (lifecycle: see
    scara_smc.nodes.process_node; activate starts the run, deactivate is safe torque off
    for the rest of it)."""

    kind = default_name = 'plant'
    parameter_class = PlantNodeParameters
    activates_itself = False  # autostart (once connected), ~/start or a manager activate it

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        # for users without a lifecycle manager: configure if need be, then activate
        self.create_service(Trigger, '~/start', self._on_start_request)
        self._own = self._entities()

    def configure(self, params: PlantNodeParameters) -> None:
        values = self.parameter_values
        self._loop = PlantLoop.of(params)
        setup = self._loop.side.setup
        self._period = setup.period
        self._period_ns = self._loop.period_ns
        self._joint_names = list(params.joint_names)
        self._timeout = params.lock_step_timeout
        self._settle = params.start_settle_time
        self._after_run = params.after_run
        self._hold_period = params.hold_publish_period
        self._spin_margin_ns = round(params.deadline_spin_margin * 1e9)
        self._start_lead_ns = params.start_lead_periods * self._period_ns
        self._evaluation_every = build.evaluation_every(params)
        self._clock_every = params.clock_period_samples
        self._marker_every = params.marker_period_samples
        self._arm = setup.plant.arm  # its geometry, for the markers
        self._frame = params.frame_id
        self._create_endpoints(params, build.robot_description(params))
        self._gate = MatchGate(self, [p for p in (self._state_pub, self._true_pub,
                                                  self._clock_pub) if p],
                               optional=[p for p in (self._marker_pub, self._start_pub) if p],
                               holdup=self._recorder_unready)
        # the recorder's count of joint states received (0: ready), if it reports one
        self._recorded: int | None = None
        self._unready_since: float | None = None  # writers matched, the recorder silent
        self._recorder_wait_since: float | None = None
        self._progress_sub: Subscription | None = None
        self.guard.expect(self._command_sub.topic_name,
                          {graph_node_name(self, params.graph_nodes.controller)})
        self._follow_recorder(params.required_subscriber)
        self._diagnostics_due = False  # real_time: published in the next slack
        self._diagnostics_waited = False
        self._diagnostics_cost_ns = 0  # what the last publish took (CLOCK_MONOTONIC)
        self._started = False
        self._ready_since: float | None = None
        self._events = RateLimitedLog(self.get_logger())
        self._last_state: tuple[int, tuple, tuple] | None = None  # (stamp, q, effort) published
        self._start_timer = (self.create_timer(_POLL_INTERVAL, self._check_autostart,
                                               clock=self.steady)
                             if params.autostart else None)
        if self.lock_step:
            self.create_timer(_POLL_INTERVAL, self._check_watchdog, clock=self.steady)
        watch_start_parameters(self, 'plant', values, lambda: self._started,
                               self._apply_start_parameters)
        self.add_diagnostic_task(LOOP_TASK, self._loop_status)
        self.get_logger().info(
            f"{params.time_mode}: {setup.samples} samples of {self._period * 1e3:g} ms; "
            f"joint states on {self._state_pub.topic_name}, commands on "
            f"{self._command_sub.topic_name} ({params.command_interface}); "
            + ('autostart' if params.autostart else 'waiting for ~/start or activate'))

    def _create_endpoints(self, params: PlantNodeParameters, description: str) -> None:
        """The publishers, the command subscription and ~/start, with the layouts the
        per-period messages are written and read with."""
        qos = self.stream_qos
        self._state_pub = self.create_publisher(JointState, JOINT_STATES, qos)
        self._true_pub = self.create_publisher(JointState, private(TRUE_JOINT_STATES), qos)
        self._clock_pub = self.create_publisher(Clock, CLOCK, qos) if self.lock_step else None
        # as robot_state_publisher offers it, so that one on a full install needs no setup
        self._description_pub = self.create_publisher(String, ROBOT_DESCRIPTION, LATCHED_QOS)
        self._complete_pub = self.create_publisher(UInt64, private(RUN_COMPLETE), LATCHED_QOS)
        self._start_pub = (None if self.lock_step else
                           self.create_publisher(Time, private(RUN_START), LATCHED_QOS))
        self._description_pub.publish(String(data=description))
        self._marker_pub = self.create_publisher(MarkerArray, private(PLANT_MARKERS), MARKER_QOS)
        interface = params.command_interface
        # the per-period messages as bytes at their offsets (scara_smc.nodes.wire): the
        # controller's own commands are read there, any other message is deserialized
        self._state_layout = wire.joint_state(self._joint_names)
        self._clock_layout = wire.clock()
        if interface == 'joint_state':
            self._command_layout = wire.joint_command(self._joint_names)
            self._command_sub = self.create_subscription(
                JointState, COMMAND_TOPICS[interface], self._on_joint_state_command, qos,
                raw=True)
        else:
            self._command_layout = wire.array_command(len(self._joint_names))
            self._command_sub = self.create_subscription(
                Float64MultiArray, COMMAND_TOPICS[interface], self._on_array_command, qos,
                raw=True)

    # --- starting -----------------------------------------------------------------------

    def _follow_recorder(self, recorder: str) -> None:
        """Wait for ``recorder`` (required_subscriber, '' for none) before the first sample
        (_recorder_unready) and, in lock-step, whenever it reports on <recorder>/progress
        that it has fallen behind; that topic is its alone (InputGuard)."""
        self._gate.require([recorder])
        if self._progress_sub is not None:
            self.guard.expected.pop(self._progress_sub.topic_name, None)
            self.destroy_subscription(self._progress_sub)
            self._progress_sub = None
        self._recorded = self._unready_since = None
        if recorder:
            progress = self._progress_sub = self.create_subscription(
                UInt64, f'{recorder}/{RECORDER_PROGRESS}', self._on_recorder_progress,
                PROGRESS_QOS)
            self.guard.expect(progress.topic_name, {recorder})

    def _apply_start_parameters(self, changed: dict) -> None:
        """autostart or required_subscriber set before the start (watch_start_parameters)."""
        if 'required_subscriber' in changed:
            self._follow_recorder(changed['required_subscriber'])
        if changed.get('autostart') and self._start_timer is None:
            self._start_timer = self.create_timer(_POLL_INTERVAL, self._check_autostart,
                                                  clock=self.steady)
        elif changed.get('autostart') is False and self._start_timer is not None:
            self._start_timer.cancel()
            self.destroy_timer(self._start_timer)
            self._start_timer = None

    def missing_links(self) -> list[str]:
        """What the plant still waits for before it can start: a controller (a publisher of
        commands) subscribed to the joint states and to both setpoint topics, and a publisher
        of each setpoint topic (the trajectory), in lock-step subscribed to /clock (a
        trajectory that missed the first clock would never publish, and the run would wait
        for a command), all by their resolved (remapped) names. Another subscriber of those
        topics (a recorder) does not stand in for the controller."""
        if self.intruded:
            return ['no intruder: ' + self.guard.describe()]
        command_topic = self._command_sub.topic_name
        controllers = endpoint_node_names(self.get_publishers_info_by_topic(command_topic))
        if not controllers:
            return [f'a publisher on {command_topic} (the controller)']
        missing = []
        setpoints = [self.resolve_topic_name(t) for t in (SETPOINT_POSE, SETPOINT_TWIST)]
        for topic in (self._state_pub.topic_name, *setpoints):
            if not controllers & endpoint_node_names(self.get_subscriptions_info_by_topic(topic)):
                missing.append(f"{' or '.join(sorted(controllers))} subscribed to {topic}")
        for topic in setpoints:
            if self.count_publishers(topic) < 1:  # count_*() apply no remap rules
                missing.append(f'a publisher on {topic} (the trajectory)')
        trajectories = endpoint_node_names(self.get_publishers_info_by_topic(setpoints[0]))
        clock = self._clock_pub.topic_name if self._clock_pub else None
        if clock and trajectories and not trajectories & endpoint_node_names(
                self.get_subscriptions_info_by_topic(clock)):
            missing.append(f"{' or '.join(sorted(trajectories))} subscribed to {clock}")
        return missing

    def graph_connected(self) -> bool:
        """True once the controller and the trajectory generator are matched."""
        return not self.missing_links()

    def _check_autostart(self) -> None:
        missing = [] if self._started else self.missing_links()
        if self._started or missing:
            if missing:
                self._events('info', 'waiting', 'waiting to start for ' + ', '.join(missing))
            self._ready_since = None
            return
        now = time.monotonic()
        if self._ready_since is None:
            self._ready_since = now
        if now - self._ready_since >= self._settle and self._start_timer is not None:
            self.try_activate('autostart')  # (activate cancels the timer)

    def _on_start_request(self, request, response):
        """~/start: configure (when unconfigured) and activate, for users without a
        lifecycle manager."""
        if self.lifecycle_state == 'unconfigured' and self.request_transition(
                'configure', '~/start') != SUCCESS:
            response.success = False
            response.message = f'not configured: {self.configure_error}'
        elif self.lifecycle_state not in ('inactive', 'active'):
            response.success, response.message = False, f'the node is {self.lifecycle_state}'
        elif self._loop.finished:
            response.success, response.message = False, self._complete_text()
        elif self.lifecycle_state == 'active':
            response.success, response.message = False, ALREADY_STARTED
        elif refusal := self.try_activate('~/start'):
            response.success, response.message = False, refusal
        else:
            response.success, response.message = True, 'started'
        return response

    def _complete_text(self) -> str:
        return (f'the run is complete ({self._loop.sample + 1} samples); cleanup and configure '
                'the plant (or start it again) for another run')

    def activate(self) -> str | None:
        """Start the run, if it can start."""
        if self._loop.finished:
            return self._complete_text()
        if self._started:
            return ALREADY_STARTED
        if missing := self.missing_links():
            return 'not connected yet: waiting for ' + ', '.join(missing)
        if self._start_timer is not None:
            self._start_timer.cancel()
        self._started = True
        self._events.forget('waiting')
        self._gate.when_open(self._first_sample)
        return None

    def deactivate(self) -> None:
        """Safe torque off for the rest of the run: no command is taken any more; in real
        time the joint states go on until the run's end, in lock-step the run stops."""
        loop = self._loop
        under_way = loop.sample >= 0 and not loop.finished
        loop.refuse_commands()
        loop.safe_torque_off()
        if self.lock_step and not loop.finished:
            loop.finish()
        if under_way:
            self.get_logger().warning('deactivated during the run: safe torque off for the '
                                      'rest of it')

    def _first_sample(self) -> None:
        if self._loop.finished:  # deactivated (lock-step) before the gate opened
            return
        if self.lock_step:
            self.get_logger().info('starting the experiment')
            self._publish_sample(0)
            return
        # sample 0 start_lead_periods from now, its stamp announced at once: the trajectory's
        # first setpoints reach the controller before it (the first on_deadline publishes it)
        lead = self._start_lead_ns
        clock = DeadlineClock(self._period_ns, self._spin_margin_ns)
        clock.start(time.monotonic_ns() + lead, wait_for_origin=True)
        origin = self.get_clock().now().nanoseconds + lead
        self._loop.start_deadlines(origin)
        if self._start_pub is not None:  # (real_time has one)
            self._start_pub.publish(to_time(origin))
        self.get_logger().info(f'starting the experiment: sample 0 in {lead * 1e-6:g} ms '
                               f'(start_lead_periods), stamped {origin} ns')
        self.deadline_clock = clock

    # --- one sample ---------------------------------------------------------------------

    def _publish_sample(self, index: int) -> None:
        """Read the encoders at the state of sample ``index`` and publish it (the true
        state follows, on every evaluation_period_samples.<time_mode>-th published sample)."""
        stamp = self._loop.stamp_ns(index)
        if self._clock_pub is not None and index % self._clock_every == 0:  # lock-step
            self._clock_pub.publish(self._clock_layout.encode(stamp))
        sample = self._loop.read_sample(index, time.monotonic())
        self._state_pub.publish(self._state_layout.encode(
            stamp, sample.position, sample.velocity, sample.effort))
        self._last_state = (stamp, sample.position, sample.effort)
        if self._marker_every and index % self._marker_every == 0:
            self._marker_pub.publish(arm_markers(link_points(self._arm, sample.position),
                                                 self._frame, to_time(stamp)))
        if sample.ordinal % self._evaluation_every == 0:
            state = self._loop.side.state
            self._true_pub.publish(self._state_layout.encode(stamp, state.q, state.qd,
                                                             sample.effort))

    def _finish(self) -> None:
        self._loop.finish()
        self.deadline_clock = None
        samples = self._loop.sample + 1
        self.get_logger().info(f'experiment complete: {samples} samples; after_run '
                               f'{self._after_run}')
        self.publish_diagnostics()
        self._complete_pub.publish(UInt64(data=samples))
        if self._after_run == 'hold':
            self._hold_timer = self.create_timer(self._hold_period, self._hold_final_state,
                                                 clock=self.steady)
        elif self._after_run == 'exit':
            rclpy.try_shutdown(context=self.context)  # the runtime flushes, then exits 0

    def _hold_final_state(self) -> None:
        """after_run hold: the final measured joint state again, stamped now: in lock-step
        simulated time goes on in steps of hold_publish_period (on /clock as well)."""
        if self._last_state is None:  # (held only after the run, which published)
            return
        stamp, position, effort = self._last_state
        if self._clock_pub is not None:  # lock-step
            stamp += round(self._hold_period * 1e9)
            self._clock_pub.publish(self._clock_layout.encode(stamp))
        else:
            stamp = self.get_clock().now().nanoseconds
        self._last_state = (stamp, position, effort)
        self._state_pub.publish(self._state_layout.encode(stamp, position,
                                                          (0.0,) * len(position), effort))
        if self._marker_every:  # the arm at rest, for a viewer that comes after the run
            self._marker_pub.publish(arm_markers(link_points(self._arm, position),
                                                 self._frame, to_time(stamp)))

    # --- commands -----------------------------------------------------------------------

    def _on_joint_state_command(self, raw: bytes) -> None:
        self._take_command(raw, self._joint_state_command)

    def _on_array_command(self, raw: bytes) -> None:
        self._take_command(raw, self._array_command)

    def _take_command(self, raw: bytes, read) -> None:
        """A command as ``read`` reads it (torque, stamp or None), or counted as rejected."""
        try:
            torque, stamp = read(raw)
        except MessageError as error:
            self._reject(str(error))
            return
        self._on_command(torque, stamp)

    def _joint_state_command(self, raw: bytes) -> tuple[tuple[float, ...], int]:
        if (fast := self._command_layout.decode(raw)) is not None:  # the controller's shape
            stamp, torque = fast
            return finite_values(torque, 'effort'), stamp
        msg = deserialize_message(raw, JointState)
        return (ordered_joint_values(msg.name, msg.effort, self._joint_names, 'effort'),
                to_ns(msg.header.stamp))

    def _array_command(self, raw: bytes) -> tuple[tuple[float, ...], None]:
        if (fast := self._command_layout.decode(raw)) is not None:
            return finite_values(fast[1], 'effort'), None
        msg = deserialize_message(raw, Float64MultiArray)
        if len(msg.data) != len(self._joint_names):
            raise MessageError(f'{len(msg.data)} values for {len(self._joint_names)} joints')
        return ordered_joint_values(self._joint_names, msg.data, self._joint_names,
                                    'effort'), None

    def _reject(self, reason: str) -> None:
        """A command that could not be read: counted and logged."""
        self._loop.reject()
        self._log_rejected(reason)

    def _log_rejected(self, reason: str) -> None:
        self._events('warning', 'rejected', f'command rejected: {reason}')

    def _on_command(self, torque, stamp: int | None) -> None:
        """A command answering the sample stamped ``stamp`` (None: the latest sample)."""
        loop = self._loop
        was_off = loop.torque_off
        outcome = loop.on_command(torque, stamp, time.monotonic())
        if outcome is Command.FUTURE:
            self._log_rejected(f'stamp {stamp} ns answers no published sample')
        elif outcome is Command.REPEATED and stamp is not None:  # (only a stamp repeats)
            self._second_commander(stamp)
        elif outcome is Command.LAST:
            self._finish()
        elif outcome is Command.TAKEN and self.lock_step:
            self._next_lock_step_sample()
        if was_off and not loop.torque_off:
            self._events('info', 'torque_on', 'commands are back: torque on')
        if outcome is Command.TAKEN and self._diagnostics_due and self._slack_fits_diagnostics():
            self.publish_diagnostics()  # in the slack of this period

    # --- intruders ----------------------------------------------------------------------

    def _second_commander(self, stamp: int) -> None:
        """A command answered a sample already answered: another node commands (maybe
        under the controller's name). Commands are refused at once; the graph check names
        the writers and stops the run."""
        loop = self._loop
        loop.refuse_commands()
        t = (stamp - loop.stamp_ns(0)) * 1e-9
        self.guard.second_writer(self._command_sub.topic_name,
                                  f'a command for t = {t:.3f} s, a sample already answered')

    def respond_to_intruder(self) -> str:
        loop = self._loop
        loop.counters.intruder_events += 1
        loop.refuse_commands()  # real time: safe torque off for the rest of the run
        return 'safe torque off, commands ignored' if loop.sample >= 0 else 'not starting'

    def respond_to_runaway(self) -> str:
        loop = self._loop
        loop.counters.runaway_events += 1
        loop.refuse_commands()
        if not self.must_stop_the_run():
            loop.safe_torque_off()
        return 'safe torque off'

    def must_stop_the_run(self) -> bool:
        """lock_step: a run under way stops (a run in real time goes on in safe torque
        off)."""
        return self.lock_step and self._loop.sample >= 0 and not self._loop.finished

    def _recorder_unready(self) -> str:
        """What the first sample still waits for from the recorder, once the plant's writers
        have matched its readers ('' for nothing).

        A writer that counts a reader is not yet a reader that counts the writer: a
        volatile sample written in between never reaches it. So a recorder that reports
        its progress is waited for until it says (progress 0, RECORDER_READY_INTERVAL)
        that its readers of the plant's topics count their writers; a recorder that
        reports none (ros2 bag) is given start_settle_time from the writers' match.
        """
        progress = self._progress_sub
        if progress is None or self._recorded is not None:
            return ''
        if progress.get_publisher_count() > 0:
            return f'{progress.topic_name} (the recorder matched to every writer)'
        now = time.monotonic()
        if self._unready_since is None:
            self._unready_since = now
        return '' if now - self._unready_since >= self._settle else 'start_settle_time'

    def _recorder_behind(self) -> bool:
        """lock_step: the recorder reports more than RECORDER_MAX_LAG joint states fewer
        than published (only a recorder that reports its progress is waited for)."""
        return (self._recorded is not None and self._progress_sub is not None
                and self._progress_sub.get_publisher_count() > 0
                and self._loop.read_count - self._recorded > RECORDER_MAX_LAG)

    def _next_lock_step_sample(self) -> None:
        if self._recorder_behind():
            if self._recorder_wait_since is None:
                self._recorder_wait_since = time.monotonic()
            return
        self._recorder_wait_since = None
        self._publish_sample(self._loop.sample + 1)

    def _on_recorder_progress(self, msg: UInt64) -> None:
        self._recorded = msg.data
        if self._recorder_wait_since is not None and not self._loop.finished:
            self._next_lock_step_sample()

    # --- real-time loop ---------------------------------------------------------------

    def on_deadline(self, now_ns: int) -> None:
        """Deadline of the next sample (called by the runtime at ``now_ns``, monotonic)."""
        clock, loop = self.deadline_clock, self._loop
        if clock is None:  # (the runtime calls it only while the clock runs)
            return
        late_ns = now_ns - clock.deadline_ns()
        index, missed = clock.advance(now_ns)
        was_off = loop.torque_off
        sample = loop.on_deadline(now_ns, late_ns, index, missed)
        if sample is None:
            self._finish()
            return
        index = sample
        if loop.torque_off and not was_off:
            self._events('warning', 'torque_off',
                         f'no valid command for {loop.command_timeout_periods} periods '
                         '(command_timeout_periods): safe torque off')
        self._publish_sample(index)
        if self._diagnostics_due:  # due since the last period and no slack came: now
            if self._diagnostics_waited:
                self.publish_diagnostics()
            else:
                self._diagnostics_waited = True

    # --- watchdog and diagnostics -------------------------------------------------------

    def _check_watchdog(self) -> None:
        loop = self._loop
        if loop.finished or loop.sample < 0:
            return
        if self._recorder_wait_since is not None:
            if time.monotonic() - self._recorder_wait_since > self._timeout:
                progress = self._progress_sub.topic_name if self._progress_sub else 'progress'
                self.abort(f'the recorder {progress} reports '
                            f'{self._recorded} of {loop.read_count} joint states and has not '
                            f'caught up within lock_step_timeout = {self._timeout:g} s')
            return
        if loop.awaiting_stamp is None:
            return
        waited = time.monotonic() - loop.published_at
        if waited > self._timeout:
            t = loop.sample * self._period
            count, newest = loop.out_of_step
            if count:
                cause = (f'{count} command(s) for other samples arrived meanwhile (the newest '
                         f'for t = {(newest or 0) * 1e-9:.3f} s): plant and controller are out '
                         'of step (a restarted node, or forged joint states or commands)')
            else:
                cause = ('is the controller running and publishing on '
                         f'{self._command_sub.topic_name}?')
            self.abort(f'no command for sample {loop.sample} (t = {t:.3f}'
                        f' s) within lock_step_timeout = {self._timeout:g} s: {cause}')

    def abort(self, message: str) -> None:
        self._loop.finish()
        super().abort(message)

    def loop_statistics(self) -> dict:
        """Counters and timing of the loop so far (PlantLoop.statistics)."""
        return self._loop.statistics()

    def on_diagnostics_timer(self) -> None:
        """Publish now unless the real-time loop runs: then in its next slack."""
        if self.deadline_clock is None:
            self._events.flush()
            self.publish_diagnostics()
        else:
            self._diagnostics_due = True

    def publish_diagnostics(self, level: int | None = None, message: str = '') -> None:
        self._diagnostics_due = self._diagnostics_waited = False
        started = time.monotonic_ns()
        super().publish_diagnostics(level, message)
        self._diagnostics_cost_ns = time.monotonic_ns() - started

    def _slack_fits_diagnostics(self) -> bool:
        """Real time: the time left before the next deadline's guard band holds the
        diagnostics (_DIAGNOSTICS_SLACK_FACTOR times what the last publish took)."""
        clock = self.deadline_clock
        return clock is None or (clock.guard_ns() - time.monotonic_ns()
                                 >= _DIAGNOSTICS_SLACK_FACTOR * self._diagnostics_cost_ns)

    def _loop_status(self) -> Status:
        stats = self.loop_statistics()
        loop = self._loop
        level = WARN if (stats['rejected_commands'] or stats.get('late_periods')
                         or loop.torque_off) else OK
        message = ('complete' if loop.finished else 'waiting to start'
                   if loop.sample < 0 else 'safe torque off: no commands'
                   if loop.torque_off else 'running')
        stats['torque_off'] = loop.torque_off
        return level, message, stats


def main(args=None) -> int:
    return run_nodes([PlantNode], args)


if __name__ == '__main__':
    raise SystemExit(main())
