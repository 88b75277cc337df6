"""CPU one publication costs its writer, against the rest of a 1 ms period's work.

A writer process publishes the plant's JointState at 1 kHz (a sleep between publications)
on the graph's real-time QoS (stream_qos('real_time')) to a reader in another process that
takes every message, as the recorder does. The writer's CPU time (every thread: the Python
one and Fast DDS's) per period is measured with no publication, with one, and with four
(the evaluation streams: true state, F, sigma, e), each way the nodes could publish it: the
message object (rclpy converts it field by field) and its bytes from
scara_smc.nodes.wire (what the nodes do). The first publication of a period wakes Fast
DDS's threads and costs the most; each further one in the same period is what thinning the
evaluation streams (evaluation_period_samples.real_time) saves the writer. The machine's
speed (bench/core_speed.py's law and plant steps) is printed beside it.

Run: .venv/bin/python bench/publish_cost.py [--periods 3000] [--repeat 3]
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

import benchlib  # noqa: F401 (sets loopback-only discovery and a domain id)
import rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState

from scara_smc.nodes import wire
from scara_smc.nodes.qos import recorder_qos, stream_qos

TOPIC = 'bench_publish_cost'
PERIOD_S = 0.001


def reader(seconds: float) -> None:
    rclpy.init()
    node = Node('bench_publish_reader')
    node.create_subscription(JointState, TOPIC, lambda _: None, recorder_qos(), raw=True)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)


JOINTS = ['base_joint', 'elbow_joint']


def as_message(k: int) -> JointState:
    """The k-th state as a message object, the way a node fills one."""
    msg = JointState(name=JOINTS)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
    msg.position, msg.velocity, msg.effort = (k * 1e-3, 0.5), (1.0, -1.0), (2.0, 3.0)
    return msg


def as_bytes(layout: wire.MessageLayout):
    """The k-th state as the nodes publish it: the layout's bytes."""
    return lambda k: layout.encode(k * 1_000_000, (k * 1e-3, 0.5), (1.0, -1.0), (2.0, 3.0))


def cpu_per_period_us(publisher, make, publications: int, periods: int) -> float:
    """Writer CPU per 1 ms period (us) with ``publications`` messages in each, each made by
    ``make(k)`` as it is published."""
    start = time.process_time_ns()
    for k in range(periods):
        for _ in range(publications):
            publisher.publish(make(k))
        time.sleep(PERIOD_S)
    return (time.process_time_ns() - start) * 1e-3 / periods


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--periods', type=int, default=3000)
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--role', choices=['writer', 'reader'], default='writer',
                        help=argparse.SUPPRESS)
    parser.add_argument('--seconds', type=float, default=0.0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.role == 'reader':
        reader(args.seconds)
        return
    print(f'machine: {benchlib.machine()}')
    print(benchlib.core_speed(), flush=True)
    budget = 60.0 + 3 * args.repeat * args.periods * PERIOD_S * 6
    peer = subprocess.Popen([sys.executable, __file__, '--role', 'reader',
                             '--seconds', str(budget)])
    try:
        rclpy.init()
        node = Node('bench_publish_writer')
        publisher = node.create_publisher(JointState, TOPIC, stream_qos('real_time'))
        deadline = time.monotonic() + 30
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)  # discovery traffic settles
        ways = {'message': as_message, 'bytes': as_bytes(wire.joint_state(JOINTS))}
        figures = {(way, count): [] for way in ways for count in (0, 1, 4)}
        for _ in range(args.repeat):  # interleaved, so that drifts of the host cancel
            for way, count in figures:
                figures[(way, count)].append(cpu_per_period_us(publisher, ways[way], count,
                                                               args.periods))
        medians = {key: statistics.median(values) for key, values in figures.items()}
        for (way, count), values in figures.items():
            print(f'{way:7s} {count} publication(s) per period: writer CPU '
                  f'{medians[(way, count)]:6.1f} us per period '
                  f"(runs: {', '.join(f'{v:.0f}' for v in values)})", flush=True)
        for way in ways:
            first = medians[(way, 1)] - medians[(way, 0)]
            further = (medians[(way, 4)] - medians[(way, 1)]) / 3
            print(f'{way:7s} the first publication of a period: {first:.1f} us; each further '
                  f'one: {further:.1f} us', flush=True)
        print(benchlib.core_speed(), flush=True)
    finally:
        peer.kill()
        peer.wait()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
