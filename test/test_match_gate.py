"""MatchGate and readers it can never match: named in the log, once, even when the reader's
node name reaches the graph only after the gate has opened.

The node, its writer, its timers and its executor are real rclpy; only the node's answer to
``get_subscriptions_info_by_topic`` is staged, because a reader whose node has no name yet
(its discovery sample on its way) cannot be made on demand in a real graph."""
import time

import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.topic_endpoint_info import TopicEndpointInfo, TopicEndpointTypeEnum
from std_msgs.msg import UInt64

from scara_smc.nodes.graph import MatchGate

pytestmark = pytest.mark.usefixtures('ros_context')

TOPIC = '/gate_test'
LATCHED_READER = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)


class StagedGraphNode(Node):
    """A node whose graph shows one transient-local reader of TOPIC, of no known node until
    ``name_after`` s have passed (never, for None)."""

    def __init__(self, name_after: float | None) -> None:
        super().__init__('gate_test')
        self._named_at = None if name_after is None else time.monotonic() + name_after

    def get_subscriptions_info_by_topic(self, topic_name, no_mangle=False):
        if topic_name != TOPIC:
            return []
        named = self._named_at is not None and time.monotonic() >= self._named_at
        return [TopicEndpointInfo(
            node_name='latched_reader' if named else '_NODE_NAME_UNKNOWN_',
            node_namespace='/', topic_type='std_msgs/msg/UInt64',
            endpoint_type=TopicEndpointTypeEnum.SUBSCRIPTION, qos_profile=LATCHED_READER)]


def run_gate(name_after: float | None, spin_s: float) -> bool:
    """Ask a gate on a volatile writer of TOPIC for the first sample, then spin ``spin_s`` s.
    True if the gate let the sample go at once, unheld by the reader."""
    node = StagedGraphNode(name_after)
    writer = node.create_publisher(UInt64, TOPIC, 10)  # volatile: the reader never matches
    gate = MatchGate(node, [writer], report_after=0.5, naming_interval=0.02)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    opened: list[bool] = []
    try:
        gate.when_open(lambda: opened.append(True))
        at_once = bool(opened)
        end = time.monotonic() + spin_s
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
    finally:
        executor.shutdown()
        node.destroy_node()
    return at_once and opened == [True]


def warnings_of(err: str) -> list[str]:
    return [line for line in err.splitlines() if 'not waiting for' in line]


@pytest.mark.parametrize('name_after', [0.0, 0.2])
def test_a_reader_that_can_never_match_is_named_once_even_when_its_name_comes_late(
        name_after, capfd):
    assert run_gate(name_after, spin_s=1.5)  # the reader does not hold the first sample
    lines = warnings_of(capfd.readouterr().err)
    assert len(lines) == 1, lines
    assert ('not waiting for /latched_reader on /gate_test: its QoS can never match'
            in lines[0])
    assert 'transient-local' in lines[0]


def test_a_reader_that_never_gets_a_name_is_counted_once_the_gate_gives_up_looking(capfd):
    assert run_gate(None, spin_s=1.5)
    lines = warnings_of(capfd.readouterr().err)
    assert len(lines) == 1, lines
    assert 'not waiting for 1 reader(s) of no known node on /gate_test' in lines[0]


def test_the_gate_stops_looking_once_it_has_named_the_reader():
    node = StagedGraphNode(0.0)
    writer = node.create_publisher(UInt64, TOPIC, 10)
    gate = MatchGate(node, [writer], report_after=0.5, naming_interval=0.02)
    try:
        gate.when_open(lambda: None)
        assert not list(node.timers)  # named at once: nothing left to look for
    finally:
        node.destroy_node()
