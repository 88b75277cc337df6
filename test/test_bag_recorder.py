"""The built-in recorder's topic registration, cut short as an interrupt would cut it, and
the drain after the nodes stop."""
import os
import signal
import time

import pytest
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from scara_smc.experiment.bag import BagRecorder
from scara_smc.experiment.processes import Interrupted, interrupts_held, raise_interrupted
from scara_smc.experiment.recording import (
    DRAIN_AFTER_STOP,
    DRAIN_QUIET,
    DRAIN_TIMEOUT,
    drain,
)
from scara_smc.nodes.streams import Stream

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


def test_each_message_written_moves_the_time_of_the_newest(node, tmp_path):
    recorder = BagRecorder(tmp_path / 'bag', node, STREAMS)
    recorder.open_topics({'joint_states': '/joint_states',
                          'robot_description': '/robot_description'})
    before = time.monotonic()
    assert recorder.last_message_time <= before
    recorder.write('joint_states', _raw(JointState(name=['a'])), 1)
    assert recorder.last_message_time >= before
    recorder.close()


class _Arrivals:
    """A recorder whose messages arrive at the given times (s) of a simulated clock."""

    def __init__(self, last_before: float, arrivals=()) -> None:
        self.now = 0.0
        self.last_message_time = last_before
        self._arrivals = sorted(arrivals)

    def clock(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += seconds
        while self._arrivals and self._arrivals[0] <= self.now:
            self.last_message_time = self._arrivals.pop(0)


@pytest.mark.parametrize('last_before, arrivals, ends_at', [
    # quiet since before the stop: the drain's own minimum
    (-1.0, (), DRAIN_AFTER_STOP),
    # the newest message 0.25 s before the stop: quiet from then on
    (-0.25, (), DRAIN_QUIET - 0.25),
    # messages still arriving after the stop: quiet from the newest
    (-1.0, (0.05, 0.3), 0.3 + DRAIN_QUIET),
    # never quiet: the timeout
    (-1.0, tuple(0.01 * k for k in range(2000)), DRAIN_TIMEOUT),
])
def test_the_drain_ends_once_quiet_since_the_newest_message(last_before, arrivals, ends_at):
    recorder = _Arrivals(last_before, arrivals)
    drain(recorder, clock=recorder.clock, sleep=recorder.sleep)
    assert ends_at <= recorder.now + 1e-9 < max(ends_at, DRAIN_AFTER_STOP) + 0.021
