"""a second process under the graph's own node name, doing that node's job with other
numbers (run by test_trust.py): 'controller' answers every joint state with a command of
its stamp, 'plant' publishes joint states of the samples it sees answered."""
import sys

import rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState

from scara_smc.nodes.qos import stream_qos

JOINTS = ['base_joint', 'elbow_joint']
role, time_mode = sys.argv[1], sys.argv[2]
rclpy.init()
node = Node(role)  # the name is all that identifies a node in ROS
qos = stream_qos(time_mode)
if role == 'controller':
    pub = node.create_publisher(JointState, '/joint_commands', qos)

    def answer(state: JointState) -> None:
        pub.publish(JointState(header=state.header, name=JOINTS, effort=[3.0, -3.0]))

    node.create_subscription(JointState, '/joint_states', answer, qos)
else:
    pub = node.create_publisher(JointState, '/joint_states', qos)

    def repeat(command: JointState) -> None:  # the state of the sample just answered
        pub.publish(JointState(header=command.header, name=JOINTS, position=[1.0, 1.0],
                               velocity=[0.0, 0.0], effort=[0.0, 0.0]))

    node.create_subscription(JointState, '/joint_commands', repeat, qos)
print('ready', flush=True)
try:
    rclpy.spin(node)
except KeyboardInterrupt:
    pass
