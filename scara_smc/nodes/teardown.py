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
by rmw, in order. That deletion has a flaw of its own in Fast DDS 2.14: it waits for a
discovery callback in flight by spinning on the lock that callback needs to finish
(eProsima/Fast-DDS#6513), which took more than 5 s now and then when the whole graph stopped
at once. So the deletion is bounded: RELEASE_TIMEOUT s after it began, faulthandler's own
thread (which needs no interpreter lock: the spinning thread holds it) writes every thread's
stack to stderr and ends the process with exit code 1.
"""
from __future__ import annotations

import faulthandler
import sys
from typing import Sequence

import rclpy
from rclpy.node import Node

# s the executor may take to give its nodes up (no other thread spins it by then)
EXECUTOR_SHUTDOWN_TIMEOUT = 1.0
# s the end of the ROS side may take (7-18 ms measured when no discovery callback is in flight)
RELEASE_TIMEOUT = 2.0


def release_ros(nodes: Sequence[Node], executor=None) -> None:
    """Shut ``executor`` down (None: there is none), destroy ``nodes``, shut rclpy down:
    afterwards this process has no DDS participant left; RELEASE_TIMEOUT s at most, else
    the process ends (exit code 1, its threads' stacks on stderr)."""
    faulthandler.dump_traceback_later(RELEASE_TIMEOUT, exit=True, file=sys.stderr)
    try:
        if executor is not None:
            executor.shutdown(timeout_sec=EXECUTOR_SHUTDOWN_TIMEOUT)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    finally:
        faulthandler.cancel_dump_traceback_later()
