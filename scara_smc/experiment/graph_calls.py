"""Waiting on the graph and calling its nodes' services from a tool: wait_until, service calls
that are sent again while unanswered, the nodes' parameters, and the thread that spins the
tool's nodes."""
from __future__ import annotations

import functools
import threading
import time
from typing import Any, Callable

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from scara_smc.nodes.streams import (  # noqa: F401 (the observer's streams, as before)
    Stream,
    experiment_streams,
    recorded_streams,
)


class GraphTimeout(RuntimeError):
    """The graph did not connect, start or finish in time; the text says what is missing."""


class ObserverRunner:
    """Spins an observer (and any other nodes) in a background thread."""

    def __init__(self, nodes: list[Node], spin_timeout: float = 0.05) -> None:
        from rclpy.experimental import EventsExecutor
        self._executor = EventsExecutor()
        self._nodes = list(nodes)
        for node in nodes:
            self._executor.add_node(node)
        self._stop = threading.Event()
        self._spin_timeout = spin_timeout
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            while not self._stop.is_set() and rclpy.ok():
                self._executor.spin_once(timeout_sec=self._spin_timeout)
        except ExternalShutdownException:  # rclpy shut down (Ctrl-C): the thread ends
            pass

    def stop(self) -> None:
        """Stop spinning (the nodes stay, for what is still read from them)."""
        self._stop.set()
        self._thread.join(timeout=5.0)

    def release(self) -> None:
        """Stop, destroy the nodes and shut rclpy down (scara_smc.nodes.teardown: no DDS
        participant is left for the process's exit)."""
        from scara_smc.nodes.teardown import release_ros
        self.stop()
        release_ros(self._nodes, self._executor)


def wait_until(condition: Callable[[], bool], timeout: float, what: Callable[[], str],
               poll: float = 0.02, alive: Callable[[], None] | None = None) -> None:
    """Poll ``condition`` until true; GraphTimeout with ``what()`` after ``timeout`` s.

    ``alive`` is called on every poll and may raise to abort the wait (a dead process).
    """
    deadline = time.monotonic() + timeout
    while not condition():
        if alive is not None:
            alive()
        if time.monotonic() > deadline:
            raise GraphTimeout(what())
        time.sleep(poll)


# s: a service call still unanswered after this is sent again. service_is_ready() shows
# that the service's request reader has matched the client, not that its response writer
# has matched the client's reader; a response it cannot deliver yet, rmw_fastrtps drops
# ("failed to send response (timeout)"), and the call would wait for ever.
CALL_RESEND_AFTER = 1.0


def _answered_or(future, settled: Callable[[], bool] | None) -> bool:
    return future.done() or (settled is not None and settled())


def call_service(client, request, timeout: float, what: Callable[[], str],
                 alive: Callable[[], None] | None = None,
                 settled: Callable[[], bool] | None = None) -> tuple[Any, bool]:
    """``client``'s response to ``request`` (its node spun by another thread), sent again
    every CALL_RESEND_AFTER s while unanswered, and whether it was sent again (an earlier
    request may then have been carried out, its answer lost); GraphTimeout with ``what()``
    after ``timeout`` s. ``settled``: another sign that the request was carried out (the
    node's own event): once it holds, the wait ends without the answer (response None)."""
    deadline = time.monotonic() + timeout
    resent = False
    while True:
        future = client.call_async(request)
        left = deadline - time.monotonic()
        try:
            wait_until(functools.partial(_answered_or, future, settled),
                       max(min(CALL_RESEND_AFTER, left), 0.0), what, alive=alive)
            if not future.done():  # settled: the answer is not waited for
                client.remove_pending_request(future)
                return None, resent
            return future.result(), resent
        except GraphTimeout:
            client.remove_pending_request(future)
            if left <= CALL_RESEND_AFTER:
                raise
        resent = True


def call_node_service(node: Node, service_type, target: str, service: str, request,
                  timeout: float, alive: Callable[[], None] | None):
    """The response of ``target``'s (a fully qualified name) ~/``service`` to ``request``,
    called from ``node`` (spun by another thread); GraphTimeout when there is no service or
    no answer within ``timeout`` s."""
    client = node.create_client(service_type, f"{target.rstrip('/')}/{service}")
    try:
        wait_until(lambda: client.service_is_ready(), timeout,
                   lambda: f'{target}: no ~/{service} service', alive=alive)
        return call_service(client, request, timeout,
                            lambda: f'{target}: no answer from {service}', alive)[0]
    finally:
        node.destroy_client(client)


def node_parameters(node: Node, target: str, names: list[str], timeout: float,
                    alive: Callable[[], None] | None = None) -> dict[str, Any]:
    """The values of ``names`` that node ``target`` (a fully qualified name) holds, through
    its ~/get_parameters service, as plain Python values; names it does not declare are left
    out. GraphTimeout when it does not answer within ``timeout`` s. ``node`` makes the call
    and must be spun by another thread (ObserverRunner)."""
    from rcl_interfaces.msg import ParameterType
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python

    from scara_smc.nodes.ros_parameters import plain
    names = sorted(names)
    response = call_node_service(node, GetParameters, target, 'get_parameters',
                             GetParameters.Request(names=names), timeout, alive)
    return {name: plain(parameter_value_to_python(value))
            for name, value in zip(names, response.values)
            if value.type != ParameterType.PARAMETER_NOT_SET}


def set_node_parameters(node: Node, target: str, values: dict[str, Any], timeout: float,
                        alive: Callable[[], None] | None = None) -> list[str]:
    """Set ``values`` on node ``target`` (a fully qualified name) through its
    ~/set_parameters service; 'name: reason' of each one it refused. GraphTimeout when it
    does not answer within ``timeout`` s (``node`` spun by another thread)."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    names = sorted(values)
    request = SetParameters.Request(parameters=[
        Parameter(name, value=values[name]).to_parameter_msg() for name in names])
    response = call_node_service(node, SetParameters, target, 'set_parameters', request, timeout,
                             alive)
    return [f'{name}: {result.reason}' for name, result in zip(names, response.results)
            if not result.successful]
