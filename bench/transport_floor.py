"""Transport floor: lock-step ping-pong of sensor_msgs/JointState with the graph's QoS.

Two nodes bounce one JointState back and forth (reliable, KEEP_ALL, as the lock-step graph),
both spun like the graph's nodes (EventsExecutor, spin_once); reported in round trips per
second, once between two processes and once with both nodes in one process. Then, for the
choices behind the graph: the one-process figure on rclpy's SingleThreadedExecutor instead
of the EventsExecutor, and the ping-pong with a third process subscribed to both topics as
the recorder is (every message then also crosses to another process), in one and in two
processes, and with that listener inside the one process instead.

Run: .venv/bin/python bench/transport_floor.py [--seconds 5]
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import time

import benchlib  # also sets loopback-only discovery and a domain id
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from scara_smc.nodes.qos import stream_qos


# Each measurement uses topics of its own (a suffix), so that no endpoint of an earlier one
# can still be matched to it.
# The nodes keep out of /rosout: several measurements in one process use the same names.
class Ponger(Node):
    def __init__(self, suffix: str = ''):
        super().__init__('bench_ponger', enable_rosout=False)
        qos = stream_qos('lock_step')
        self.pub = self.create_publisher(JointState, 'bench_pong' + suffix, qos)
        self.create_subscription(JointState, 'bench_ping' + suffix, self.pub.publish, qos)


class Pinger(Node):
    def __init__(self, suffix: str = ''):
        super().__init__('bench_pinger', enable_rosout=False)
        qos = stream_qos('lock_step')
        self.suffix = suffix
        self.pub = self.create_publisher(JointState, 'bench_ping' + suffix, qos)
        self.create_subscription(JointState, 'bench_pong' + suffix, self._on_pong, qos)
        self.msg = JointState(name=['base_joint', 'elbow_joint'], position=[0.1, 0.2],
                              velocity=[0.0, 0.0], effort=[0.0, 0.0])
        self.count = 0

    def _on_pong(self, msg):
        self.count += 1
        self.pub.publish(self.msg)


class Listener(Node):
    """Takes every message of both topics, as the recorder does (raw CDR bytes)."""

    def __init__(self, suffix: str = ''):
        super().__init__('bench_listener', enable_rosout=False)
        qos = stream_qos('lock_step')
        for topic in ('bench_ping' + suffix, 'bench_pong' + suffix):
            self.create_subscription(JointState, topic, lambda _: None, qos, raw=True)


def measure(executor, pinger: Pinger, seconds: float, readers: int = 1) -> float:
    deadline = time.monotonic() + 30
    while (pinger.pub.get_subscription_count() < readers
           or pinger.count_publishers('bench_pong' + pinger.suffix) < 1
           or pinger.count_subscribers('bench_pong' + pinger.suffix) < readers):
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


def _serve(node_type: type, suffix: str) -> None:
    rclpy.init()
    executor = EventsExecutor()
    executor.add_node(node_type(suffix))
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException, RuntimeError):
        pass  # terminated by the measuring process


def _start(role: str, suffix: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, __file__, f'--{role}', '--suffix', suffix],
                            stderr=subprocess.DEVNULL)


def variants(seconds: float) -> dict[str, float]:
    """Round trips per second on the SingleThreadedExecutor, and with a listening process."""
    result = {}
    rclpy.init()
    try:
        pinger, ponger = Pinger('_single'), Ponger('_single')
        executor = SingleThreadedExecutor()
        executor.add_node(pinger)
        executor.add_node(ponger)
        result['one_process_single_threaded'] = measure(executor, pinger, seconds)
        executor.shutdown()
        executor = EventsExecutor()
        nodes = [Pinger('_inproc'), Ponger('_inproc'), Listener('_inproc')]
        for node in nodes:
            executor.add_node(node)
        result['one_process_with_listener_inside'] = measure(executor, nodes[0], seconds,
                                                             readers=2)
        for suffix, key in (('_listened1', 'one_process_with_listener'),
                            ('_listened2', 'two_processes_with_listener')):
            listen = _start('listen', suffix)
            pong = _start('pong', suffix) if suffix.endswith('2') else None
            try:
                executor = EventsExecutor()
                nodes = [Pinger(suffix)] + ([] if pong else [Ponger(suffix)])
                for node in nodes:
                    executor.add_node(node)
                result[key] = measure(executor, nodes[0], seconds, readers=2)
            finally:
                for proc in (listen, pong):
                    if proc:
                        proc.terminate()
                        proc.wait()
    finally:
        rclpy.try_shutdown()
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=5.0)
    parser.add_argument('--pong', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--listen', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--suffix', default='', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.pong or args.listen:
        _serve(Ponger if args.pong else Listener, args.suffix)
        return
    print(f'machine: {benchlib.machine()}')
    print(benchlib.core_speed(), flush=True)
    result = floors(args.seconds)
    print(f"ping-pong, 2 processes: {result['two_processes']:8.0f} round trips/s")
    print(f"ping-pong, 1 process:   {result['one_process']:8.0f} round trips/s")
    more = variants(args.seconds)
    print(f"ping-pong, 1 process, SingleThreadedExecutor: "
          f"{more['one_process_single_threaded']:8.0f} round trips/s")
    print(f"ping-pong, 1 process + a listening process:   "
          f"{more['one_process_with_listener']:8.0f} round trips/s")
    print(f"ping-pong, 1 process + a listener inside it: "
          f"{more['one_process_with_listener_inside']:8.0f} round trips/s")
    print(f"ping-pong, 2 processes + a listening process: "
          f"{more['two_processes_with_listener']:8.0f} round trips/s")


if __name__ == '__main__':
    main()
