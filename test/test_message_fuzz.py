"""Property-based fuzzing of every message handler: bad messages are rejected and counted,
never applied to the physics or sent to a motor."""
import math
import time

import pytest
import rclpy
from geometry_msgs.msg import PoseStamped, TwistStamped
from graph_support import configured
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from scara_smc.core.setpoints import SetpointBuffer
from scara_smc.nodes import wire
from scara_smc.nodes.commands import CommandReader
from scara_smc.nodes.controller_node import ControllerNode
from scara_smc.nodes.messages import MessageError, to_time
from scara_smc.nodes.plant_node import PlantNode

JOINTS = ['base_joint', 'elbow_joint']
names = st.lists(st.sampled_from(JOINTS + ['wrist_joint', '']), max_size=4)
numbers = st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), max_size=4)
# the bytes a DDS writer sends (the graph's own shapes are read at their offsets), or
# rclpy's serialize_message (whatever its buffer held in the padding: deserialized)
as_sent = st.sampled_from([wire.serialized, serialize_message])
FUZZ = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


def usable(joint_names, *fields) -> bool:
    """The oracle: both joints named once each, every field as long as the names, finite."""
    if not all(joint_names.count(j) == 1 for j in JOINTS):
        return False
    for values in fields:
        if len(values) != len(joint_names):
            return False
        if not all(math.isfinite(values[joint_names.index(j)]) for j in JOINTS):
            return False
    return True


@pytest.fixture(scope='module')
def nodes():
    rclpy.init()
    overrides = [Parameter('required_subscriber', value='')]
    plant = configured(PlantNode(parameter_overrides=[*overrides,
                                                      Parameter('autostart', value=False)]))
    controller = configured(ControllerNode(parameter_overrides=overrides))
    yield plant, controller
    plant.destroy_node()
    controller.destroy_node()
    rclpy.try_shutdown()


@FUZZ
@given(joint_names=names, effort=numbers, serialize=as_sent)
def test_plant_rejects_unusable_joint_state_commands(nodes, joint_names, effort, serialize):
    plant, _ = nodes
    loop = plant._loop
    state, rejected = loop.side.state, loop.counters.rejected_commands
    plant._on_command_message(serialize(JointState(name=joint_names, effort=effort)))
    # nothing reaches the physics before the experiment starts
    assert loop.side.state == state
    assert loop.counters.rejected_commands == rejected + (not usable(joint_names, effort))


@FUZZ
@given(data=numbers, serialize=as_sent)
def test_plant_rejects_unusable_array_commands(data, serialize):
    """(command_interface float64_multi_array: the plant's reader of array commands)"""
    reader = CommandReader('float64_multi_array', JOINTS)
    good = len(data) == 2 and all(math.isfinite(v) for v in data)
    try:
        torque, stamp = reader.read(serialize(Float64MultiArray(data=data)))
    except MessageError:
        assert not good
    else:
        assert good and torque == tuple(data) and stamp is None


stamps = iter(range(1, 10 ** 9))


def next_sample_stamp(controller) -> int:
    """The stamp of the sample after the last one answered, ns (lock-step: the only one the
    controller takes next)."""
    previous = controller._loop.previous_stamp
    return 1_000_000 if previous is None else previous + 1_000_000


@FUZZ
@given(joint_names=names, position=numbers, velocity=numbers, with_effort=st.booleans(),
       serialize=as_sent)
def test_controller_commands_only_on_usable_joint_states(nodes, joint_names, position,
                                                         velocity, with_effort, serialize):
    _, controller = nodes
    stamp = to_time(next_sample_stamp(controller))
    for msg, value in ((PoseStamped(), 'pose'), (TwistStamped(), 'twist')):
        msg.header.stamp, msg.header.frame_id = stamp, 'base_link'
        if value == 'pose':
            msg.pose.position.x, msg.pose.position.y = -0.3, 0.3
            controller._on_pose(serialize(msg))
        else:
            controller._on_twist(serialize(msg))
    controller._gate._open = True  # no subscribers here: let the first sample out
    sent, rejected = controller.counters.samples, controller.counters.rejected_states
    # with an effort per name, as the plant sends it
    effort = [0.0] * len(joint_names) if with_effort else []
    controller._on_joint_state(serialize(JointState(
        header=PoseStamped().header.__class__(stamp=stamp), name=joint_names,
        position=position, velocity=velocity, effort=effort)))
    good = usable(joint_names, position, velocity)
    assert controller.counters.samples == sent + good
    assert controller.counters.rejected_states == rejected + (not good)


@FUZZ
@given(frame=st.sampled_from(['base_link', 'map', '', 'world']),
       x=st.floats(allow_nan=True, allow_infinity=True), y=st.floats(allow_nan=True),
       serialize=as_sent)
def test_controller_rejects_setpoints_from_the_wrong_frame_or_not_finite(nodes, frame, x, y,
                                                                         serialize):
    _, controller = nodes
    rejected = controller.counters.rejected_setpoints
    msg = PoseStamped()
    msg.header.stamp, msg.header.frame_id = to_time(10 ** 12 + next(stamps)), frame
    msg.pose.orientation.w = 1.0  # the trajectory's shape
    msg.pose.position.x, msg.pose.position.y = x, y
    controller._on_pose(serialize(msg))
    good = frame == 'base_link' and math.isfinite(x) and math.isfinite(y)
    assert controller.counters.rejected_setpoints == rejected + (not good)


def test_controller_rejects_a_joint_state_whose_stamp_goes_backwards(nodes):
    _, controller = nodes
    controller._gate._open = True
    later = next_sample_stamp(controller)
    for stamp in (later - 1_000_000, later):
        controller._loop.setpoints.add_position(stamp, (-0.3, 0.3))
        controller._loop.setpoints.add_velocity(stamp, (0.0, 0.0))

    def state(stamp):
        msg = JointState(name=JOINTS, position=[1.7, 1.6], velocity=[0.0, 0.0])
        msg.header.stamp = to_time(stamp)
        return msg

    controller._on_joint_state(wire.serialized(state(later)))
    sent, rejected = controller.counters.samples, controller.counters.rejected_states
    controller._on_joint_state(wire.serialized(state(later - 1_000_000)))
    assert controller.counters.rejected_states == rejected + 1
    assert controller.counters.samples == sent


def test_lock_step_controller_never_keeps_an_answered_samples_state_in_place_of_the_next(nodes):
    """A joint state of a sample already answered (a second plant's, late) is rejected: it
    does not take the place of the next sample's state, which waits for its setpoint."""
    _, controller = nodes
    controller._gate._open = True
    answered = next_sample_stamp(controller)
    waiting = answered + 1_000_000

    def state(stamp):
        msg = JointState(name=JOINTS, position=[1.7, 1.6], velocity=[0.0, 0.0])
        msg.header.stamp = to_time(stamp)
        return wire.serialized(msg)

    def setpoint(stamp):
        controller._add_setpoint(SetpointBuffer.add_position, 'base_link', stamp, -0.3, 0.3)
        controller._add_setpoint(SetpointBuffer.add_velocity, 'base_link', stamp, 0.0, 0.0)

    setpoint(answered)
    controller._on_joint_state(state(answered))
    controller._on_joint_state(state(waiting))  # before its setpoint: it waits
    sent, rejected = controller.counters.samples, controller.counters.rejected_states
    controller._on_joint_state(state(answered - 1_000_000))  # its setpoints are gone
    assert controller.counters.rejected_states == rejected + 1
    setpoint(waiting)
    assert controller.counters.samples == sent + 1  # the waiting state was answered
    assert controller._loop.previous_stamp == waiting


def test_lock_step_controller_takes_a_joint_state_ahead_of_the_schedule_for_a_second_commander(
        nodes):
    _, controller = nodes
    controller._gate._open = True
    ahead = next_sample_stamp(controller) + 3_000_000  # three samples further on
    controller._loop.setpoints.add_position(ahead, (-0.3, 0.3))
    controller._loop.setpoints.add_velocity(ahead, (0.0, 0.0))
    msg = JointState(name=JOINTS, position=[1.7, 1.6], velocity=[0.0, 0.0])
    msg.header.stamp = to_time(ahead)
    sent = controller.counters.samples
    controller._on_joint_state(wire.serialized(msg))
    # lock-step: one plant publishes a sample only once the one before it is answered, so
    # another node answers it: the controller stops commanding and reports a second writer
    assert controller.intruded and controller.guard.suspected
    assert controller.counters.samples == sent and controller._loop.previous_stamp < ahead
    controller.intruded = False  # (the module's other tests use the same node)
    controller.guard._suspected.clear()


def test_lock_step_plant_names_commands_for_other_samples_when_it_gives_up(nodes, monkeypatch):
    plant, _ = nodes
    aborted = []
    monkeypatch.setattr(plant, 'abort', aborted.append)
    loop = plant._loop
    monkeypatch.setattr(loop, 'sample', 5)
    monkeypatch.setattr(loop, 'awaiting_stamp', 5_000_000)
    monkeypatch.setattr(loop, 'out_of_step', (0, None))
    plant._on_command((1.0, 1.0), 9_000_000)  # answers a sample that was never published
    monkeypatch.setattr(loop, 'published_at', time.monotonic() - 2 * plant._timeout)
    plant._check_watchdog()
    assert len(aborted) == 1 and 'out of step' in aborted[0] and 't = 0.009 s' in aborted[0]
