"""What a node's process asks of the kernel (scheduling, CPUs, memory lock) and what its
runaway watchdog allows, from the node's parameters (``scheduling.*``, ``time_mode``), and
the whole graph's check before any node starts."""
from __future__ import annotations

from typing import Any, Mapping, Protocol

from scara_smc.params import build
from scara_smc.params.errors import ParameterError, shown
from scara_smc.params.node_parameters import (
    SchedulingValues,
    typed,
)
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


# With scheduling.cpus 'auto' under fifo or rr, the node that paces the loop takes the last
# CPU of the process's affinity and every other node the one before it: the plant and the
# controller never share a core, and a message between them never waits for the other's
# work; on one CPU nothing is pinned.
PACING_NODE = 'plant'


class Scheduled(Protocol):
    """What the requests read of a node's typed parameters (params.node_parameters): every
    node's and the recorder's have it."""

    time_mode: str
    scheduling: SchedulingValues


def scheduling_request(params: Scheduled, node: str) -> SchedulingRequest:
    """What the process of ``node`` asks of the kernel, from ``scheduling.*`` and
    ``time_mode``.

    ``auto`` policy: fifo in real_time, other in lock_step; ``auto`` memory lock and idle
    polling: on under fifo or rr; ``auto`` CPUs: see PACING_NODE (none under other). CPUs
    must exist here.
    """
    scheduling = params.scheduling
    policy = scheduling.policy
    if policy == 'auto':
        policy = 'fifo' if params.time_mode == 'real_time' else 'other'
    real_time = policy in REAL_TIME_POLICIES
    lock, text, idle = scheduling.lock_memory, scheduling.cpus, scheduling.cpu_idle
    try:
        cpus = auto_cpus(node) if text == 'auto' and real_time else (
            () if text == 'auto' else parse_cpu_list(text))
    except ValueError as error:
        raise ParameterError(f"parameter 'scheduling.cpus' = {shown(text)}: "
                             f'{error}') from None
    request = SchedulingRequest(
        policy=policy, priority=scheduling.priority, cpus=cpus,
        lock_memory=lock == 'locked' or (lock == 'auto' and real_time),
        idle_poll=idle == 'poll' or (idle == 'auto' and real_time),
        cpu_time_limit_s=scheduling.cpu_time_limit,
        loop_thread_only=scheduling.threads == 'loop',
        required=scheduling.required)
    try:
        check_request(request)
    except RequestError as error:
        value = getattr(scheduling, error.field)
        raise ParameterError(f"parameter 'scheduling.{error.field}' = {shown(value)}: "
                             f'{error}') from None
    return request


def runaway_budget(scheduling: SchedulingValues) -> RunawayBudget:
    """What the process's watchdog allows its real-time threads (``scheduling.runaway_*``)."""
    window = scheduling.runaway_window
    return RunawayBudget(share=scheduling.runaway_budget, window_s=window,
                         check_period_s=window / 10,
                         startup_window_s=max(scheduling.runaway_startup_window, window),
                         starvation_s=scheduling.runaway_starvation)


def auto_cpus(node: str) -> tuple[int, ...]:
    """The CPU of ``node`` under scheduling.cpus 'auto' (see PACING_NODE)."""
    cpus = available_cpus()
    if len(cpus) < 2:
        return ()
    return (cpus[-1],) if node == PACING_NODE else (cpus[-2],)


def check_graph(values: Mapping[str, Values]) -> None:
    """Build what each node builds at start from checked ``values`` (node -> values) and
    check each node's scheduling request on this machine, before any node starts."""
    params = {node: typed(node, node_values) for node, node_values in values.items()}
    build.experiment_setup(params['plant'])
    build.path(params['trajectory'].path)
    build.control_law(params['controller'],
                      build.law_gains(values['controller'], params['controller'].control_law))
    for node, node_params in params.items():
        scheduling_request(node_params, node)
