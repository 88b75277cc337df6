"""composed: every node of the graph (scara_smc.registry: plant, trajectory, controller and
any registered) in one process on one EventsExecutor.

Same nodes, topics and parameters as the separate executables (``ros2 run scara_smc
composed --ros-args --params-file ...`` applies each node's section of the file); rclpy has
no intra-process transport, but one executor in one process avoids two process hops per
period and runs lock-step several times faster.
"""
from __future__ import annotations

from typing import Callable

from scara_smc import registry
from scara_smc.nodes.process_node import ProcessNode
from scara_smc.nodes.runtime import run_nodes


def graph() -> list[Callable[[], ProcessNode]]:
    """The node classes of the graph, in the registry's order."""
    return [spec.load() for spec in registry.graph_nodes()]


def main(args=None) -> int:
    return run_nodes(graph(), args)


if __name__ == '__main__':
    raise SystemExit(main())
