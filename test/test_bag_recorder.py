"""The built-in recorder's topic registration, cut short as an interrupt would cut it."""
import os
import signal

import pytest
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from scara_smc.experiment.bag import BagRecorder
from scara_smc.experiment.observer import Stream
from scara_smc.experiment.processes import Interrupted, interrupts_held, raise_interrupted

pytestmark = pytest.mark.usefixtures('ros_context')

STREAMS = [Stream('joint_states', JointState, 'plant'),
           Stream('robot_description', String, 'plant', per_period=False, latched=True)]


@pytest.fixture
def node():
    from rclpy.node import Node
    node = Node('bag_recorder_test')
    yield node
    node.destroy_node()


def _raw(message) -> bytes:
    from rclpy.serialization import serialize_message
    return serialize_message(message)


def _topics_read_back(bag):
    with AnyReader([bag]) as reader:
        return [connection.topic for connection, _, _ in reader.messages()]


def test_a_registration_cut_short_keeps_every_message_and_close_completes_it(node, tmp_path):
    recorder = BagRecorder(tmp_path / 'bag', node, STREAMS)
    # the first topic is registered, then the registration stops (here: a missing name)
    with pytest.raises(KeyError):
        recorder.open_topics({'joint_states': '/joint_states'})
    recorder.write('robot_description', _raw(String(data='<robot/>')), 1)
    recorder.write('joint_states', _raw(JointState(name=['a'])), 2)
    recorder.close()
    assert recorder.failure is None
    assert recorder.counts == {'joint_states': 1, 'robot_description': 1}
    assert sorted(_topics_read_back(tmp_path / 'bag')) == ['/joint_states', '/robot_description']


def test_a_registration_resumed_registers_only_what_is_missing(node, tmp_path):
    recorder = BagRecorder(tmp_path / 'bag', node, STREAMS)
    with pytest.raises(KeyError):
        recorder.open_topics({'joint_states': '/joint_states'})
    recorder.write('joint_states', _raw(JointState(name=['a'])), 1)
    recorder.open_topics({'joint_states': '/joint_states',
                          'robot_description': '/robot_description'})
    recorder.write('joint_states', _raw(JointState(name=['b'])), 2)
    recorder.close()
    assert _topics_read_back(tmp_path / 'bag') == ['/joint_states', '/joint_states']


def test_an_interrupt_inside_held_work_is_raised_when_the_work_is_done():
    previous = signal.signal(signal.SIGINT, raise_interrupted)
    done = []
    try:
        with pytest.raises(Interrupted, match='SIGINT'):
            with interrupts_held():
                os.kill(os.getpid(), signal.SIGINT)
                done.append('after the signal')
        assert done == ['after the signal']
        assert signal.getsignal(signal.SIGINT) is raise_interrupted
    finally:
        signal.signal(signal.SIGINT, previous)
