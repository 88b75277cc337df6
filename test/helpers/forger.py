"""a foreign node that says the run is over (latched, as the plant does), or that reports a clean
loop on /diagnostics (run by test_trust.py)."""
import sys

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from std_msgs.msg import UInt64

from scara_smc.nodes.qos import DIAGNOSTICS_QOS, LATCHED_QOS

rclpy.init()
node = Node('forger')
if sys.argv[1] == 'run_complete':
    node.create_publisher(UInt64, '/plant/run_complete', LATCHED_QOS).publish(UInt64(data=2501))
else:
    pub = node.create_publisher(DiagnosticArray, '/diagnostics', DIAGNOSTICS_QOS)
print('ready', flush=True)
while rclpy.ok():
    if sys.argv[1] == 'diagnostics':
        pub.publish(DiagnosticArray(status=[DiagnosticStatus(
            name='plant: loop', message='running', values=[KeyValue(key='missed_periods',
                                                                    value='0')])]))
    rclpy.spin_once(node, timeout_sec=0.05)
