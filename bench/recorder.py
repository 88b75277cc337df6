"""Recorder throughput: messages per second the built-in recorder writes with zero loss.

A second process publishes N sensor_msgs/JointState per topic on K topics as fast as the
reliable KEEP_ALL QoS lets it (a recorder that falls behind slows the publisher down); the
recorder in this process writes them to an MCAP bag. Prints the
rate and checks that the bag holds every message.

Run: .venv/bin/python bench/recorder.py [--messages 20000] [--topics 1,3,9]
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import benchlib
import rclpy
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState

from scara_smc.experiment.bag import BagRecorder
from scara_smc.experiment.graph_calls import ObserverRunner
from scara_smc.experiment.observer import ExperimentObserver
from scara_smc.nodes.streams import Stream

# the publisher waits for the recorder instead of overwriting what it has not acknowledged
FLOW_CONTROLLED = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)


def publish(topics: int, messages: int) -> None:
    rclpy.init()
    node = Node('bench_blaster')
    pubs = [node.create_publisher(JointState, f'bench_topic_{i}', FLOW_CONTROLLED)
            for i in range(topics)]
    while any(p.get_subscription_count() < 1 for p in pubs):
        time.sleep(0.01)
    time.sleep(0.5)
    msg = JointState(name=['base_joint', 'elbow_joint'], position=[0.1, 0.2],
                     velocity=[0.3, 0.4], effort=[0.5, 0.6])
    for _ in range(messages):
        for p in pubs:
            p.publish(msg)
    for p in pubs:
        p.wait_for_all_acked()
    rclpy.shutdown()


def measure(topics: int, messages: int) -> tuple[float, bool, int]:
    streams = [Stream(f'bench_topic_{i}', JointState) for i in range(topics)]
    recorder = None
    first = []

    def on_message(topic, data):
        if not first:
            first.append(time.monotonic())
        recorder.write(topic, data, time.monotonic_ns())

    observer = ExperimentObserver(streams, raw=True, on_message=on_message,
                                  name='bench_recorder')
    bag = Path(tempfile.mkdtemp(prefix='bench_recorder_')) / 'bag'
    recorder = BagRecorder(bag, observer, streams)
    runner = ObserverRunner([observer])
    blaster = subprocess.Popen([sys.executable, __file__, '--publish', str(topics),
                                str(messages)])
    while observer.missing_connections(include_start=False):
        time.sleep(0.01)
    recorder.open_topics({s.topic: observer.resolved_topic(s.topic) for s in streams})
    total = topics * messages
    while sum(recorder.counts.values()) < total and blaster.poll() is None:
        time.sleep(0.01)
    while sum(recorder.counts.values()) < total and time.monotonic() - first[0] < 120:
        time.sleep(0.01)
    elapsed = time.monotonic() - first[0]
    runner.stop()
    recorder.close()
    blaster.wait()
    observer.destroy_node()
    with AnyReader([bag]) as reader:
        complete = all(c.msgcount == messages for c in reader.connections)
    size = sum(f.stat().st_size for f in bag.iterdir())
    return total / elapsed, complete, size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--messages', type=int, default=20000, help='per topic')
    parser.add_argument('--topics', default='1,3,9')
    parser.add_argument('--publish', nargs=2, type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.publish:
        publish(*args.publish)
        return
    print(f'machine: {benchlib.machine()}')
    print(benchlib.core_speed(), flush=True)
    rclpy.init()
    for topics in (int(t) for t in args.topics.split(',')):
        rate, complete, size = measure(topics, args.messages)
        print(f'{topics} topic(s) x {args.messages} JointState: {rate:7.0f} messages/s recorded, '
              f"{'none lost' if complete else 'MESSAGES LOST'}, "
              f'{size / (topics * args.messages):.0f} bytes/message in the bag')
    rclpy.shutdown()


if __name__ == '__main__':
    main()
