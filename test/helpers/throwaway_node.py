"""A node of another package, registered with scara_smc.registry through the
``scara_smc.nodes`` entry point group (test_node_registry): it declares the parameters every
graph node declares and says once, latched, that it is active."""
from std_msgs.msg import String

from scara_smc.nodes.process_node import ProcessNode
from scara_smc.nodes.qos import LATCHED_QOS
from scara_smc.nodes.runtime import run_nodes
from scara_smc.nodes.streams import Stream
from scara_smc.registry import NodeSpec

TOPIC = 'beacon/hello'


class BeaconNode(ProcessNode):
    kind = default_name = 'beacon'

    def configure(self, params):
        self._hello = self.create_lifecycle_publisher(String, '~/hello', LATCHED_QOS)
        self._period = params.period  # its GraphNodeParameters

    def on_active(self):
        self._hello.publish(String(data=f'beacon active: {self.time_mode}, T = '
                                        f'{self._period} s'))


def streams(shape):
    return [Stream(TOPIC, String, 'beacon', per_period=False, latched=True)]


SPEC = NodeSpec('beacon', 'throwaway_node:BeaconNode', 'throwaway_node:streams',
                package='throwaway_node')


def main(args=None):
    return run_nodes([BeaconNode], args)
