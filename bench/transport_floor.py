"""Transport floor: lock-step ping-pong of sensor_msgs/JointState with the graph's QoS.

Two nodes bounce one JointState back and forth (reliable, KEEP_ALL, as the lock-step graph),
both spun like the graph's nodes (EventsExecutor, spin_once); reported in round trips per
second, once between two processes and once with both nodes in one process.

Run: .venv/bin/python bench/transport_floor.py [--seconds 5]
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import time

import benchlib  # noqa: F401 (sets loopback-only discovery and a domain id)
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from scara_smc.nodes.common import stream_qos


class Ponger(Node):
    def __init__(self):
        super().__init__('bench_ponger')
        qos = stream_qos('lock_step')
        self.pub = self.create_publisher(JointState, 'bench_pong', qos)
        self.create_subscription(JointState, 'bench_ping', self.pub.publish, qos)


class Pinger(Node):
    def __init__(self):
        super().__init__('bench_pinger')
        qos = stream_qos('lock_step')
        self.pub = self.create_publisher(JointState, 'bench_ping', qos)
        self.create_subscription(JointState, 'bench_pong', self._on_pong, qos)
        self.msg = JointState(name=['base_joint', 'elbow_joint'], position=[0.1, 0.2],
                              velocity=[0.0, 0.0], effort=[0.0, 0.0])
        self.count = 0

    def _on_pong(self, msg):
        self.count += 1
        self.pub.publish(self.msg)


def measure(executor, pinger: Pinger, seconds: float) -> float:
    deadline = time.monotonic() + 30
    while pinger.pub.get_subscription_count() < 1 or pinger.count_publishers('bench_pong') < 1:
        executor.spin_once(timeout_sec=0.05)
        if time.monotonic() > deadline:
            raise RuntimeError('ponger not connected')
    for _ in range(20):
        executor.spin_once(timeout_sec=0.01)
    pinger.pub.publish(pinger.msg)
    start, first = time.monotonic(), pinger.count
    while time.monotonic() - start < seconds:
        executor.spin_once(timeout_sec=0.1)
    return (pinger.count - first) / (time.monotonic() - start)


def floors(seconds: float) -> dict[str, float]:
    """Round trips per second: two processes, and one process (both on one executor)."""
    rclpy.init()
    try:
        pong = subprocess.Popen([sys.executable, __file__, '--pong'], stderr=subprocess.DEVNULL)
        pinger = Pinger()
        executor = EventsExecutor()
        executor.add_node(pinger)
        two = measure(executor, pinger, seconds)
        pong.terminate()
        pong.wait()
        executor.remove_node(pinger)
        pinger.destroy_node()
        pinger, ponger = Pinger(), Ponger()
        executor = EventsExecutor()
        executor.add_node(pinger)
        executor.add_node(ponger)
        one = measure(executor, pinger, seconds)
    finally:
        rclpy.try_shutdown()
    return {'two_processes': two, 'one_process': one}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=5.0)
    parser.add_argument('--pong', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.pong:
        rclpy.init()
        executor = EventsExecutor()
        executor.add_node(Ponger())
        try:
            while rclpy.ok():
                executor.spin_once(timeout_sec=0.1)
        except (KeyboardInterrupt, ExternalShutdownException, RuntimeError):
            pass  # terminated by the measuring process
        return
    print(f'machine: {benchlib.machine()}')
    result = floors(args.seconds)
    print(f"ping-pong, 2 processes: {result['two_processes']:8.0f} round trips/s")
    print(f"ping-pong, 1 process:   {result['one_process']:8.0f} round trips/s")


if __name__ == '__main__':
    main()
