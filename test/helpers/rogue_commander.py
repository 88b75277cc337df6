"""well-formed commands from a node that is not the controller (run by test_trust.py)."""
import sys
import time

import rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState

from scara_smc.nodes.qos import stream_qos

rclpy.init()
node = Node('rogue_commander')
pub = node.create_publisher(JointState, '/joint_commands', stream_qos(sys.argv[1]))
print('ready', flush=True)
while rclpy.ok():
    pub.publish(JointState(name=['base_joint', 'elbow_joint'], effort=[5.0, 5.0]))
    time.sleep(0.01)
