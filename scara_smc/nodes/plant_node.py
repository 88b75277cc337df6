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
from std_srvs.srv import Trigger

from scara_smc.names import ALREADY_STARTED, COMMAND_TOPICS, LOOP_TASK
from scara_smc.nodes.commands import CommandReader
from scara_smc.nodes.diagnostics import OK, WARN, RateLimitedLog, SlackPublication
from scara_smc.nodes.graph import MatchGate, graph_node_name
from scara_smc.nodes.messages import MessageError
from scara_smc.nodes.plant_outputs import PlantOutputs
from scara_smc.nodes.plant_start import ConnectedStart, plant_missing_links
from scara_smc.nodes.process_node import SUCCESS, ProcessNode, Status
from scara_smc.nodes.recorder_pacing import RecorderPacing
from scara_smc.nodes.ros_parameters import watch_start_parameters
from scara_smc.nodes.runtime import run_nodes
from scara_smc.params import build
from scara_smc.params.node_parameters import PlantNodeParameters
from scara_smc.rt.plant_loop import Command, PlantLoop
from scara_smc.rt.realtime import DeadlineClock

# How often the plant looks at the graph while waiting to start, and at the lock-step
# watchdog, in seconds of wall time.
_POLL_INTERVAL = 0.02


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
        self._out = PlantOutputs(self, params, setup.plant.arm,
                                 build.robot_description(params),
                                 build.evaluation_every(params))
        self._commands = CommandReader(params.command_interface, self._joint_names)
        self._command_sub = self.create_subscription(
            self._commands.msg_type, COMMAND_TOPICS[params.command_interface],
            self._on_command_message, self.stream_qos, raw=True)
        self._recorder = RecorderPacing(self, self._settle, self._on_recorder_progress)
        self._gate = MatchGate(self, self._out.per_period, optional=self._out.optional,
                               holdup=self._recorder.unready)
        self.guard.expect(self._command_sub.topic_name,
                          {graph_node_name(self, params.graph_nodes.controller)})
        self._follow_recorder(params.required_subscriber)
        self._slack = SlackPublication()  # real_time: diagnostics in the next slack
        self._started = False
        self._events = RateLimitedLog(self.get_logger())
        self._autostart = ConnectedStart(self, self.missing_links,
                                         lambda: self.try_activate('autostart'), self._settle,
                                         _POLL_INTERVAL, self._events, self.steady)
        self._autostart.enable(params.autostart)
        if self.lock_step:
            self.create_timer(_POLL_INTERVAL, self._check_watchdog, clock=self.steady)
        watch_start_parameters(self, 'plant', values, lambda: self._started,
                               self._apply_start_parameters)
        self.add_diagnostic_task(LOOP_TASK, self._loop_status)
        self.get_logger().info(
            f"{params.time_mode}: {setup.samples} samples of {self._period * 1e3:g} ms; "
            f"joint states on {self._out.state.topic_name}, commands on "
            f"{self._command_sub.topic_name} ({params.command_interface}); "
            + ('autostart' if params.autostart else 'waiting for ~/start or activate'))

    # --- starting -----------------------------------------------------------------------

    def _follow_recorder(self, recorder: str) -> None:
        """Wait for ``recorder`` (required_subscriber, '' for none) before the first sample
        and, in lock-step, whenever it falls behind (RecorderPacing)."""
        self._gate.require([recorder])
        self._recorder.follow(recorder)

    def _apply_start_parameters(self, changed: dict) -> None:
        """autostart or required_subscriber set before the start (watch_start_parameters)."""
        if 'required_subscriber' in changed:
            self._follow_recorder(changed['required_subscriber'])
        if 'autostart' in changed:
            self._autostart.enable(bool(changed['autostart']))

    def missing_links(self) -> list[str]:
        """What the plant still waits for before it can start (plant_start.plant_missing_links):
        no intruder, and its controller and trajectory connected."""
        if self.intruded:
            return ['no intruder: ' + self.guard.describe()]
        out = self._out
        return plant_missing_links(self, self._command_sub.topic_name, out.state.topic_name,
                                   out.clock.topic_name if out.clock else None)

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
        self._autostart.stop()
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
        self._out.run_start(origin)
        self.get_logger().info(f'starting the experiment: sample 0 in {lead * 1e-6:g} ms '
                               f'(start_lead_periods), stamped {origin} ns')
        self.deadline_clock = clock

    # --- one sample ---------------------------------------------------------------------

    def _publish_sample(self, index: int) -> None:
        """Read the encoders at the state of sample ``index`` and publish it (the true
        state follows, on every evaluation_period_samples.<time_mode>-th published sample)."""
        stamp = self._loop.stamp_ns(index)
        if self._out.clock_due(index):  # lock-step
            self._out.clock_at(stamp)
        sample = self._loop.read_sample(index, time.monotonic())
        self._out.sample(index, stamp, sample, self._loop.side.state)

    def _finish(self) -> None:
        self._loop.finish()
        self.deadline_clock = None
        samples = self._loop.sample + 1
        self.get_logger().info(f'experiment complete: {samples} samples; after_run '
                               f'{self._after_run}')
        self.publish_diagnostics()
        self._out.run_complete(samples)
        if self._after_run == 'hold':
            self._hold_timer = self.create_timer(self._hold_period, self._hold_final_state,
                                                 clock=self.steady)
        elif self._after_run == 'exit':
            rclpy.try_shutdown(context=self.context)  # the runtime flushes, then exits 0

    def _hold_final_state(self) -> None:
        """after_run hold: the final measured joint state again, stamped now: in lock-step
        simulated time goes on in steps of hold_publish_period (on /clock as well)."""
        last = self._out.last_state
        if last is None:  # (held only after the run, which published)
            return
        if self.lock_step:
            stamp = last[0] + round(self._hold_period * 1e9)
            self._out.clock_at(stamp)
        else:
            stamp = self.get_clock().now().nanoseconds
        self._out.held(stamp)

    # --- commands -----------------------------------------------------------------------

    def _on_command_message(self, raw: bytes) -> None:
        """A command as CommandReader reads it, or counted as rejected."""
        try:
            torque, stamp = self._commands.read(raw)
        except MessageError as error:  # counted and logged
            self._loop.reject()
            self._log_rejected(str(error))
            return
        self._on_command(torque, stamp)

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
        if outcome is Command.TAKEN and self._slack.fits(self.deadline_clock):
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

    def _next_lock_step_sample(self) -> None:
        if not self._recorder.holds(self._loop.read_count):
            self._publish_sample(self._loop.sample + 1)

    def _on_recorder_progress(self) -> None:
        if self._recorder.waiting_since is not None and not self._loop.finished:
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
        if self._slack.at_deadline():  # due since the last period and no slack came
            self.publish_diagnostics()

    # --- watchdog and diagnostics -------------------------------------------------------

    def _check_watchdog(self) -> None:
        loop = self._loop
        if loop.finished or loop.sample < 0:
            return
        if self._recorder.waiting_since is not None:
            stall = self._recorder.stall(loop.read_count, self._timeout)
            if stall:
                self.abort(stall)
            return
        stall = loop.lock_step_stall(time.monotonic(), self._timeout,
                                     self._command_sub.topic_name)
        if stall:
            self.abort(stall)

    def abort(self, message: str) -> None:
        self._loop.finish()
        super().abort(message)

    def on_diagnostics_timer(self) -> None:
        """Publish now unless the real-time loop runs: then in its next slack."""
        if self.deadline_clock is None:
            self._events.flush()
            self.publish_diagnostics()
        else:
            self._slack.due = True

    def publish_diagnostics(self, level: int | None = None, message: str = '') -> None:
        self._slack.publishing(lambda: super(PlantNode, self).publish_diagnostics(level,
                                                                                  message))

    def _loop_status(self) -> Status:
        stats = self._loop.statistics()  # counters and timing of the loop so far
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
