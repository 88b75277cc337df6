"""composed: plant, trajectory and controller in one process on one EventsExecutor.

Same nodes, topics and parameters as the three separate executables (``ros2 run scara_smc
composed --ros-args --params-file ...`` applies each node's section of the file); rclpy has
no intra-process transport, but one executor in one process avoids two process hops per
period and runs lock-step several times faster.
"""
from __future__ import annotations

from scara_smc.nodes.controller_node import ControllerNode
from scara_smc.nodes.plant_node import PlantNode
from scara_smc.nodes.runtime import run_nodes
from scara_smc.nodes.trajectory_node import TrajectoryNode

GRAPH = (PlantNode, TrajectoryNode, ControllerNode)


def main(args=None) -> int:
    return run_nodes(list(GRAPH), args)


if __name__ == '__main__':
    raise SystemExit(main())
