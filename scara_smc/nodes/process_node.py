"""What a node of this package is to the process that runs it (scara_smc.nodes.runtime)."""
from __future__ import annotations

from typing import Any

from rclpy.node import Node

from scara_smc.rt.realtime import DeadlineClock, SchedulingOutcome


class ProcessNode(Node):
    """A node as run_nodes runs it.

    Set on it: ``parameter_values`` (its checked values, by declare_node_parameters) and
    ``scheduling`` (what the process got from the kernel, by run_nodes). Read from it:
    ``deadline_clock`` (while it runs, it paces the process: run_nodes calls
    ``on_deadline(now_ns)`` at each deadline), ``exit_code`` (the process's, once the node
    stops it), and ``on_runaway(text)`` is called when the process's watchdog fired.
    """

    parameter_values: dict[str, Any]
    scheduling: SchedulingOutcome | None = None
    deadline_clock: DeadlineClock | None = None
    exit_code: int = 0

    def on_deadline(self, now_ns: int) -> None:
        """The deadline of ``deadline_clock`` has come (``now_ns``: monotonic, ns)."""

    def on_runaway(self, text: str) -> None:
        """The process's runaway watchdog demoted its real-time threads (``text`` says
        which and why)."""
