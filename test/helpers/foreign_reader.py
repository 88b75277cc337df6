"""A reliable reader of /joint_states in a process of its own: 'hoard' keeps every message and
never takes one (its history fills and it stops acknowledging); 'echo' takes them like `ros2
topic echo` and is then suspended with SIGSTOP. (run by test_stalled_readers.py)."""
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

rclpy.init()
node = Node('foreign_' + sys.argv[1])
qos = (QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
       if sys.argv[1] == 'hoard' else QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
node.create_subscription(JointState, '/joint_states', lambda msg: None, qos)
print('ready', flush=True)
if sys.argv[1] == 'hoard':
    while True:
        time.sleep(1.0)
rclpy.spin(node)
