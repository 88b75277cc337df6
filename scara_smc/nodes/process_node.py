"""The base of this package's nodes: a managed (lifecycle) node over the core.

The standard lifecycle (rclpy.lifecycle, as ros2/demos lifecycle_py and ros2_control's
controllers):

- constructed: the node declares its parameters from the definitions and checks them
  (a bad value is a ParameterError: the process prints one line and exits 2); it is
  **unconfigured**, and every parameter may be set (checked as at start);
- **configure** reads the parameters as they are now and builds the run (``configure``: the
  core objects, the publishers, subscriptions, timers and services of the run); from then
  until cleanup the parameters that a run fixes (``read_only`` in the definitions) are
  refused by ``ros2 param set``, the others (the gains) are taken while the node runs;
- **activate** starts acting (``activate``): the plant starts the run once the graph is
  connected (an activate before is refused, saying what is missing), the controller
  commands, the trajectory publishes;
- **deactivate** stops acting (``deactivate``): the plant goes to safe torque off for the
  rest of the run, the controller stops commanding (in lock-step the plant waits for it up
  to lock_step_timeout: an activate within it resumes the run), the trajectory stops;
- **cleanup** destroys what configure built (a later configure builds a new run from the
  parameters as they are then), **shutdown** finalizes the node: the process exits once the
  transition has been answered.

``autostart`` (default true) drives configure and activate from the process, outside the
transition callbacks, as a lifecycle manager would (the plant activates once its graph is
connected); with ``autostart: false`` the node waits unconfigured for a manager (``ros2
lifecycle set``, launch, ``experiment``). Every transition is logged with who asked for it,
and published on the standard ``~/transition_event``.

The base owns what every node has: the parameters, the time mode and stream QoS, the
/diagnostics publisher and its tasks (diagnostic_updater's: each task returns a status,
sent with the process's scheduling), and the response to an intruder or to the runaway
watchdog (``respond_to_intruder``, ``respond_to_runaway`` say what a node does then).

The runtime (scara_smc.nodes.runtime) reads ``parameter_values``, sets ``scheduling``, calls
``on_deadline(now_ns)`` and ``on_runaway(text)``, and exits with ``exit_code`` once ``finalized``.
"""
from __future__ import annotations

from typing import Any, Callable

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.lifecycle.publisher import LifecyclePublisher

from scara_smc.names import DIAGNOSTICS
from scara_smc.nodes.diagnostics import ERROR, diagnostic_array, scheduling_status, with_response
from scara_smc.nodes.graph import InputGuard, service_clients, steady_clock
from scara_smc.nodes.qos import DIAGNOSTICS_QOS, stream_qos
from scara_smc.nodes.ros_parameters import (
    apply_time_mode,
    check_parameter_changes,
    declare_node_parameters,
    node_parameter_values,
    plain,
)
from scara_smc.params import definitions
from scara_smc.params.errors import ParameterError
from scara_smc.params.node_parameters import GraphNodeParameters
from scara_smc.rt.realtime import DeadlineClock, SchedulingOutcome

# (level, message, key-values) of a diagnostic task
Status = tuple[int, str, dict[str, Any]]

SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE


class ProcessNode(LifecycleNode):
    """A node of the graph (see the module docstring). Subclasses set ``kind`` (its
    parameters' node in the definitions), ``default_name``, ``parameter_class`` and
    ``activates_itself``, and implement ``configure``, ``activate`` and ``deactivate``."""

    kind = ''
    default_name = ''
    parameter_class: Any = GraphNodeParameters  # its typed parameters (params.node_parameters)
    activates_itself = True  # False: the node waits in inactive for its activate
    parameter_values: dict[str, Any]  # those the run was configured with, by dotted name
    parameters: Any  # the same, typed (parameter_class)
    guard: InputGuard  # the run's: who may publish on its inputs
    intruded = False  # an intruder was found in this run: the node stops acting on its inputs
    scheduling: SchedulingOutcome | None = None
    deadline_clock: DeadlineClock | None = None
    exit_code: int = 0

    def __init__(self, **kwargs) -> None:
        self._configuring = False
        self._parameter_callbacks: list[tuple[Callable, Callable]] = []  # configure's
        super().__init__(self.default_name, **kwargs)
        self.parameter_values = declare_node_parameters(self, self.kind)  # checked
        self.steady = steady_clock()  # wall-time timers, whatever time_mode says
        self.lifecycle_state = 'unconfigured'
        self.finalized = False  # shut down: the runtime ends the process
        self.runaway: str | None = None  # the watchdog's report, once it fired
        self.guard = InputGuard(self, {})
        self._tasks: list[tuple[str, Callable[[], Status]]] = []
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS,
                                                      DIAGNOSTICS_QOS)
        self._refuse_invalid_transitions()
        self.add_on_set_parameters_callback(self._check_parameters_for_state)
        self._own = self._entities()  # what lives as long as the node; the rest is the run's
        self.activation_refusal = ''  # why the last activate failed
        self.configure_error: Exception | None = None  # why the last configure failed
        self._requester = 'a lifecycle manager'  # who asked for the transition under way

    @property
    def autostart(self) -> bool:
        """Whether the process configures and activates the node by itself."""
        return bool(self.get_parameter('autostart').value)

    def start_lifecycle(self) -> None:
        """autostart: configure now and activate (the plant: once its graph is connected),
        as a lifecycle manager would, from outside the transition callbacks. A configure
        that fails raises its error (the process exits 2)."""
        if not self.autostart:
            self.get_logger().info('unconfigured: waiting for a lifecycle manager (autostart '
                                   'false): configure, then activate')
            return
        if self.request_transition('configure', 'autostart') != SUCCESS:
            error = self.configure_error
            raise error if isinstance(error, ParameterError) else ParameterError(
                f'{self.get_fully_qualified_name()} not configured: {error}')
        if self.activates_itself:
            self.request_transition('activate', 'autostart')

    def request_transition(self, transition: str, requester: str) -> TransitionCallbackReturn:
        """Trigger ``transition`` ('configure', 'activate', ...) from this process, on
        behalf of ``requester`` (autostart, ~/start); its result."""
        self._requester = requester
        try:
            return getattr(self, f'trigger_{transition}')()
        finally:
            self._requester = 'a lifecycle manager'

    # --- what a node implements ---------------------------------------------------------

    def configure(self, params: Any) -> None:
        """Build the run from the checked parameters: ``params`` (typed, ``parameter_class``; also
        ``self.parameters``); ``self.parameter_values`` holds them by dotted name."""

    def activate(self) -> str | None:
        """Start acting; why not (the transition fails), or None."""
        return None

    def on_active(self) -> None:
        """Activated, the lifecycle publishers enabled: what is due now (the controller
        answers the sample that came while it was inactive)."""

    def deactivate(self) -> None:
        """Stop acting (the plant: safe torque off)."""

    def respond_to_intruder(self) -> str:
        """An intruder was found (``intruded`` is set): act; what it does now ('not commanding')."""
        return ''

    def respond_to_runaway(self) -> str:
        """The watchdog demoted real-time threads (``runaway`` is set): act; what it does then."""
        return ''

    def must_stop_the_run(self) -> bool:
        """Whether an intruder or a runaway stops the run (the process exits 1)."""
        return False

    def on_deadline(self, now_ns: int) -> None:
        """The deadline of ``deadline_clock`` has come (``now_ns``: monotonic, ns)."""

    # --- lifecycle ----------------------------------------------------------------------

    def _refuse_invalid_transitions(self) -> None:
        """~/change_state answers success false to a transition the current state does
        not have (rclpy 7.1 raises instead, out of the executor: the process would die of a
        `ros2 lifecycle set /plant activate` sent twice), and says who asked."""
        service = next(s for s in self.services if s.srv_name.endswith('/change_state'))
        change_state = service.callback

        def checked(request, response):
            self._requester = self._change_state_clients(service.srv_name)
            try:
                return change_state(request, response)
            except Exception as error:  # noqa: BLE001 (rclpy's RCLError: not a valid transition)
                self.get_logger().warning(f'transition {request.transition.id} '
                                          f'{request.transition.label!r} refused in state '
                                          f'{self.lifecycle_state}: {error}')
                response.success = False
                return response
            finally:
                self._requester = 'a lifecycle manager'
        service.callback = checked

    def _change_state_clients(self, service: str) -> str:
        """Who may have sent a ~/change_state request: the nodes with a client of it."""
        names = service_clients(self, service)
        return ('~/change_state from ' + (' or '.join(names) if names else
                                           'a client not on the graph yet'))

    def _log_transition(self, transition: str) -> None:
        self.get_logger().info(f'{transition} (from {self.lifecycle_state}), requested by '
                               f'{self._requester}')

    def try_activate(self, requester: str = 'a lifecycle manager') -> str | None:
        """Activate now (from inactive); why not, or None."""
        if self.lifecycle_state != 'inactive':
            return f'the node is {self.lifecycle_state}'
        if self.request_transition('activate', requester) == SUCCESS:
            return None
        return self.activation_refusal

    def _check_parameters_for_state(self, changes) -> SetParametersResult:
        """``ros2 param set`` by state: while unconfigured every declared parameter may
        change (checked as at start: definitions, then rules); from configure to cleanup
        those that a run fixes are refused (the node's own callbacks check the rest)."""
        declared = definitions.definitions_for(self.kind)
        names = [c.name for c in changes if c.name in declared]
        if self.lifecycle_state == 'unconfigured':
            current = {name: plain(self.get_parameter(name).value) for name in declared}
            return check_parameter_changes(self.kind, current, changes)
        fixed = sorted(name for name in names if declared[name].read_only)
        if fixed:
            return SetParametersResult(successful=False, reason=(
                f"{', '.join(fixed)}: fixed by the run from configure to cleanup "
                f'({self.get_fully_qualified_name()} is {self.lifecycle_state}); cleanup, '
                'set, then configure'))
        return SetParametersResult(successful=True)

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._log_transition('configure')
        self.guard = InputGuard(self, {})
        self.intruded = False
        self.configure_error = None
        self._configuring = True
        try:
            values = self.parameter_values = node_parameter_values(self, self.kind)
            # the base reads time_mode, graph_check_period and diagnostics_period of them
            common = self.parameter_class.from_values(values)
            self.parameters = common
            self.time_mode = common.time_mode
            self.lock_step = self.time_mode == 'lock_step'
            apply_time_mode(self, self.time_mode)
            self.stream_qos = stream_qos(self.time_mode)
            self.create_timer(common.graph_check_period, self._check_inputs, clock=self.steady)
            self.create_timer(common.diagnostics_period, self.on_diagnostics_timer,
                              clock=self.steady)
            self.configure(common)
        except Exception as error:  # noqa: BLE001 (rclpy would swallow it)
            self.configure_error = error
            if self._requester != 'autostart':  # (else the process says it, and exits 2)
                self.get_logger().error(f'not configured: {error}')
            self._configuring = False
            self._destroy_run()
            return FAILURE
        self._configuring = False
        self.lifecycle_state = 'inactive'
        return SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._log_transition('activate')
        refusal = self.activate()
        if refusal:
            self.get_logger().warning(f'not activated: {refusal}')
            self.activation_refusal = refusal
            return FAILURE
        self.lifecycle_state = 'active'
        result = super().on_activate(state)  # the lifecycle publishers publish from here
        if result == SUCCESS:
            self.on_active()
        return result

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._log_transition('deactivate')
        self.deactivate()
        self.lifecycle_state = 'inactive'
        self.publish_diagnostics()
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._log_transition('cleanup')
        self._destroy_run()
        self.lifecycle_state = 'unconfigured'
        self.get_logger().info('cleaned up: the parameters may be set; configure builds a '
                               'new run')
        return SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._log_transition('shutdown')
        if self.lifecycle_state == 'active':
            self.deactivate()
        self.lifecycle_state = 'finalized'
        # the runtime ends the process once this is answered (event published, response sent)
        self.finalized = True
        return SUCCESS

    def destroy_node(self) -> None:
        """(rclpy's, and the state machine's handle, which holds the node's and so the DDS
        participant until collected: see scara_smc.nodes.teardown)"""
        super().destroy_node()
        self._state_machine.destroy_when_not_in_use()

    def add_on_set_parameters_callback(self, callback):
        """(rclpy's, and remembered: a callback added by configure goes with cleanup)"""
        if self._configuring:
            self._parameter_callbacks.append((self.remove_on_set_parameters_callback, callback))
        return super().add_on_set_parameters_callback(callback)

    def add_post_set_parameters_callback(self, callback):
        """(rclpy's, and remembered: a callback added by configure goes with cleanup)"""
        if self._configuring:
            self._parameter_callbacks.append((self.remove_post_set_parameters_callback,
                                              callback))
        return super().add_post_set_parameters_callback(callback)

    def _entities(self) -> set:
        return {*self.publishers, *self.subscriptions, *self.timers, *self.services,
                *self.clients}

    def _destroy_run(self) -> None:
        """Destroy what was made since construction: the run's endpoints, timers, services
        and parameter callbacks, its diagnostic tasks and its deadline clock."""
        self.deadline_clock = None
        self._tasks.clear()
        for remove, callback in self._parameter_callbacks:
            remove(callback)
        self._parameter_callbacks.clear()
        for entity in self._entities() - self._own:
            if isinstance(entity, LifecyclePublisher):
                self.destroy_lifecycle_publisher(entity)
                continue
            for destroy in (self.destroy_publisher, self.destroy_subscription,
                            self.destroy_timer, self.destroy_service, self.destroy_client):
                if destroy(entity):
                    break

    # --- diagnostics --------------------------------------------------------------------

    def add_diagnostic_task(self, task: str, status: Callable[[], Status]) -> None:
        """A status on /diagnostics (diagnostic_updater's task): the first one added is the
        node's own, which also reports intruders and a runaway."""
        self._tasks.append((task, status))

    def on_diagnostics_timer(self) -> None:
        """diagnostics_period has passed: publish (a node may defer it to its slack)."""
        self.publish_diagnostics()

    def publish_diagnostics(self, level: int | None = None, message: str = '') -> None:
        """Every task's status, the first with ``level`` and ``message`` if given (else
        ERROR while an intruder or a runaway stands), and the scheduling."""
        statuses = []
        for index, (task, status) in enumerate(self._tasks):
            task_level, task_message, values = status()
            if index == 0:
                values['intruders'] = self.guard.describe()
                values['runaway'] = self.runaway or ''
                values['lifecycle'] = self.lifecycle_state
                if level is not None:
                    task_level, task_message = level, message
                elif self.intruded:
                    task_level, task_message = ERROR, with_response(
                        'intruder: ' + self.guard.describe(), self._intruder_response)
                elif self.runaway:
                    task_level, task_message = ERROR, with_response(
                        self.runaway, self._runaway_response)
            statuses.append((task, task_level, task_message, values))
        statuses.append(scheduling_status(self))
        self._diagnostics_pub.publish(diagnostic_array(self, self.get_clock().now().to_msg(),
                                                       statuses))

    # --- intruders and runaway: the response, once ---------------------------------------

    _intruder_response = ''
    _runaway_response = ''

    def _check_inputs(self) -> None:
        """graph_check_period: a writer on an input that is not the graph's own node."""
        new = self.guard.check()
        if not new:
            return
        self.intruded = True
        self._intruder_response = self.respond_to_intruder()
        text = 'intruder: ' + self.guard.describe(new)
        if self.must_stop_the_run():
            self.abort(text + '; the run is stopped')
            return
        self.get_logger().error(with_response(text, self._intruder_response))
        self.publish_diagnostics()

    def on_runaway(self, text: str) -> None:
        """The process's runaway watchdog demoted its real-time threads (called by the
        runtime, which logs ``text``: which threads and why)."""
        self.runaway = text
        self._runaway_response = self.respond_to_runaway()
        if self.must_stop_the_run():
            self.abort(text + '; the run is stopped')
            return
        self.publish_diagnostics()

    def abort(self, message: str) -> None:
        """Stop the process with exit code 1, ``message`` logged and on /diagnostics."""
        self.get_logger().error(message)
        self.publish_diagnostics(ERROR, message)
        self.exit_code = 1
        rclpy.try_shutdown(context=self.context)
