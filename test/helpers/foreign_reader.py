"""A reliable reader of /joint_states in a process of its own: 'hoard' keeps every message and
never takes one (its history fills and it stops acknowledging); 'echo' takes them like `ros2
topic echo` and is then suspended with SIGSTOP; 'latched' asks for transient-local
durability, which the graph's volatile writer never offers, so it can never be matched.
(run by test_stalled_readers.py)."""
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

rclpy.init()
node = Node('foreign_' + sys.argv[1])
qos = {'hoard': QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE),
       'echo': QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE),
       'latched': QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)}[sys.argv[1]]
node.create_subscription(JointState, '/joint_states', lambda msg: None, qos)
print('ready', flush=True)
if sys.argv[1] == 'hoard':
    while True:
        time.sleep(1.0)
rclpy.spin(node)
