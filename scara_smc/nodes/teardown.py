"""The end of a process's ROS side, while the interpreter still runs.

rmw_fastrtps deletes a context's DDS participant when rclpy shuts down with no node left, or
when its last node is destroyed after the shutdown. A node that an executor still holds is
only marked for destruction (rclpy destroys a handle when nothing uses it), so a process
that shuts rclpy down with its executor alive keeps its participant until ``exit()``. Fast
DDS then deletes it from the destructor of its static participant factory, after Python
has finalized; if another participant of the graph leaves at that moment (the rest of the
graph stopping with this process, as one Ctrl-C stops a terminal's processes), a receive
thread is inside the discovery callback the destructor waits for, and the exit can hang for
good. It was seen so: a plant still running 5 s after SIGINT, its main thread in
``DomainParticipantFactory::~DomainParticipantFactory`` and a receive thread blocked in
``onParticipantDiscovery``.

``release_ros`` gives the executor's nodes up first, so that the participant is deleted here,
by rmw, in order.
"""
from __future__ import annotations

from typing import Sequence

import rclpy
from rclpy.node import Node

# s the executor may take to give its nodes up (no other thread spins it by then)
EXECUTOR_SHUTDOWN_TIMEOUT = 1.0


def release_ros(nodes: Sequence[Node], executor=None) -> None:
    """Shut ``executor`` down (None: there is none), destroy ``nodes``, shut rclpy down:
    afterwards this process has no DDS participant left."""
    if executor is not None:
        executor.shutdown(timeout_sec=EXECUTOR_SHUTDOWN_TIMEOUT)
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown()
