"""A process on the run's domain that takes a node over: it deactivates ``argv[1]`` through
its ~/change_state, as `ros2 lifecycle set NODE deactivate` would, then (for the controller)
answers every joint state with its own biased command, under a name of its own (run by
test_control_plane.py). Prints 'deactivated: <success>'."""
import sys

import rclpy
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from rclpy.node import Node
from sensor_msgs.msg import JointState

from scara_smc.nodes.qos import stream_qos

target, time_mode = sys.argv[1], sys.argv[2]
rclpy.init()
node = Node('rogue_manager')
client = node.create_client(ChangeState, f'{target}/change_state')
while not client.wait_for_service(timeout_sec=1.0):
    pass
future = client.call_async(ChangeState.Request(
    transition=Transition(id=Transition.TRANSITION_DEACTIVATE)))
rclpy.spin_until_future_complete(node, future, timeout_sec=30.0)
print(f'deactivated: {future.result().success if future.done() else "no answer"}', flush=True)
if target.endswith('controller'):
    qos = stream_qos(time_mode)
    commands = node.create_publisher(JointState, '/joint_commands', qos)

    def answer(state: JointState) -> None:
        commands.publish(JointState(header=state.header, name=list(state.name),
                                    effort=[5.0, 1.0]))
    node.create_subscription(JointState, '/joint_states', answer, qos)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
    pass
