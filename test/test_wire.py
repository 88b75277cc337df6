"""The per-period messages as bytes (scara_smc.nodes.wire): the bytes written are the message
rclpy would serialize, the numbers read are the message's, and a message of another shape is
never read at the offsets."""
import math
import time

import pytest
from geometry_msgs.msg import PoseStamped
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from scara_smc.nodes import wire
from scara_smc.nodes.messages import to_ns
from scara_smc.nodes.qos import stream_qos

JOINTS = ['base_joint', 'elbow_joint']
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
any_float = st.floats(width=64)
ROS_TEXT = st.characters(blacklist_characters='\x00',  # a ROS string ends at a NUL
                         blacklist_categories=('Cs',))  # and is UTF-8: no lone surrogate
stamps = st.integers(min_value=0, max_value=2 ** 31 * 1_000_000_000 - 1)
PLANAR = {'pose': lambda m: m.pose.position, 'twist': lambda m: m.twist.linear,
          'planar_force': lambda m: m.wrench.force, 'planar_vector': lambda m: m.vector}


def same_number(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


@settings(max_examples=60, deadline=None)
@given(stamp=stamps, values=st.lists(any_float, min_size=6, max_size=6))
def test_a_joint_state_written_and_read_at_its_offsets(stamp, values):
    layout = wire.joint_state(JOINTS)
    position, velocity, effort = values[0:2], values[2:4], values[4:6]
    raw = layout.encode(stamp, position, velocity, effort)
    msg = deserialize_message(raw, JointState)
    assert to_ns(msg.header.stamp) == stamp and list(msg.name) == JOINTS
    assert msg.header.frame_id == ''
    for field, expected in (('position', position), ('velocity', velocity),
                            ('effort', effort)):
        assert all(map(same_number, getattr(msg, field), expected))
    decoded = layout.decode(raw)
    assert decoded[0] == stamp
    assert all(map(same_number, decoded[1] + decoded[2] + decoded[3], values))
    # the same bytes as the message built field by field
    assert raw == wire.serialized(msg)


@settings(max_examples=40, deadline=None)
@given(kind=st.sampled_from(sorted(PLANAR)), frame=st.sampled_from(['base_link', 'w', 'world']),
       stamp=stamps, x=finite, y=finite)
def test_the_planar_messages_written_and_read_at_their_offsets(kind, frame, stamp, x, y):
    layout = getattr(wire, kind)(frame)
    raw = layout.encode(stamp, x, y)
    msg = deserialize_message(raw, layout.msg_type)
    vector = PLANAR[kind](msg)
    assert (to_ns(msg.header.stamp), msg.header.frame_id, vector.x, vector.y, vector.z) == (
        stamp, frame, x, y, 0.0)
    assert layout.decode(raw) == (stamp, x, y)
    assert raw == wire.serialized(msg)


def test_commands_and_clock_written_and_read_at_their_offsets():
    command = wire.joint_command(JOINTS)
    msg = deserialize_message(command.encode(7, (1.5, -2.5)), JointState)
    assert (list(msg.name), list(msg.effort), list(msg.position)) == (JOINTS, [1.5, -2.5], [])
    array = wire.array_command(2)
    assert list(deserialize_message(array.encode(0, (3.0, 4.0)), Float64MultiArray).data) == [
        3.0, 4.0]
    assert array.decode(array.encode(0, (3.0, 4.0))) == (0, (3.0, 4.0))
    clock = wire.clock()
    assert clock.decode(clock.encode(12_000_000_345)) == (12_000_000_345,)


@pytest.mark.parametrize('other', [
    JointState(name=list(reversed(JOINTS)), position=[0.0] * 2, velocity=[0.0] * 2,
               effort=[0.0] * 2),
    JointState(name=JOINTS, position=[0.0] * 2, velocity=[0.0] * 2),
    JointState(name=JOINTS + ['wrist_joint'], position=[0.0] * 3, velocity=[0.0] * 3,
               effort=[0.0] * 3),
    JointState(name=['base_jointX', 'elbow_join'], position=[0.0] * 2, velocity=[0.0] * 2,
               effort=[0.0] * 2),
], ids=['reordered', 'no effort', 'three joints', 'other names, same length'])
def test_a_message_of_another_shape_is_not_read_at_the_offsets(other):
    assert wire.joint_state(JOINTS).decode(wire.serialized(other)) is None


def test_a_setpoint_in_another_frame_or_orientation_is_not_read_at_the_offsets():
    layout = wire.pose('base_link')
    msg = PoseStamped()
    msg.header.frame_id = 'base_lin'  # the same length of string would not do either
    msg.pose.orientation.w = 1.0
    assert layout.decode(wire.serialized(msg)) is None
    msg.header.frame_id = 'base_link'
    assert layout.decode(wire.serialized(msg)) is not None
    msg.pose.orientation.w, msg.pose.orientation.z = 0.0, 1.0
    assert layout.decode(wire.serialized(msg)) is None


@settings(max_examples=40, deadline=None)
@given(frame=st.text(ROS_TEXT, max_size=9), names=st.lists(st.text(ROS_TEXT, max_size=7),
                                                            max_size=3),
       count=st.integers(0, 3))
def test_the_padding_found_is_what_the_deserializer_skips(frame, names, count):
    """Each byte the CDR walk calls padding may hold anything: the message reads the same."""
    msg = JointState(name=names, position=[1.25] * count, velocity=[-0.5] * count)
    msg.header.frame_id = frame
    raw = wire.serialized(msg)
    ignored, length = wire.padding(msg)
    assert length == len(raw)
    assert deserialize_message(raw, JointState) == msg
    for offset in ignored:
        changed = bytearray(raw)
        changed[offset] ^= 0xA5
        assert deserialize_message(bytes(changed), JointState) == msg, offset


def test_a_dds_writer_sends_the_bytes_of_the_layout(ros_context):
    """A message published as any rclpy node does reaches a raw reader as the layout's bytes:
    so the graph's own messages are read at their offsets whoever wrote them."""
    node = Node('wire_test')
    received = []
    node.create_subscription(JointState, 'wire_test', received.append, stream_qos('real_time'),
                             raw=True)
    publisher = node.create_publisher(JointState, 'wire_test', stream_qos('real_time'))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    msg = JointState(name=JOINTS, position=[0.5, -0.25], velocity=[1.0, 2.0],
                     effort=[-3.0, 4.0])
    msg.header.stamp.sec, msg.header.stamp.nanosec = 3, 5
    try:
        deadline = time.monotonic() + 10.0
        while not received and time.monotonic() < deadline:
            publisher.publish(msg)
            executor.spin_once(timeout_sec=0.1)
        assert received, 'nothing received within 10 s'
        layout = wire.joint_state(JOINTS)
        assert received[0] == layout.encode(3_000_000_005, (0.5, -0.25), (1.0, 2.0),
                                             (-3.0, 4.0))
        assert layout.decode(received[0]) == (3_000_000_005, (0.5, -0.25), (1.0, 2.0),
                                              (-3.0, 4.0))
    finally:
        executor.shutdown()
        node.destroy_node()
