"""CPU one publication costs its writer, against the rest of a 1 ms period's work.

A writer process publishes at 1 kHz (a sleep between publications) on the graph's real-time
QoS (stream_qos('real_time')) to a reader in another process that takes every message, as
the recorder does. The writer's CPU time (every thread: the Python one and Fast DDS's) per
period is measured with no publication, with one, and with four (the evaluation streams:
true state, F, sigma, e). The first publication of a period wakes Fast DDS's threads and
costs the most; each further one in the same period is what thinning the evaluation streams
(evaluation_period_samples.real_time) saves the writer (the recorder saves what it takes
per message, bench/recorder.py). The machine's speed (bench/core_speed.py's law
and plant steps) is printed beside it.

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
from geometry_msgs.msg import Vector3Stamped
from rclpy.node import Node

from scara_smc.nodes.qos import recorder_qos, stream_qos

TOPIC = 'bench_publish_cost'
PERIOD_S = 0.001


def reader(seconds: float) -> None:
    rclpy.init()
    node = Node('bench_publish_reader')
    node.create_subscription(Vector3Stamped, TOPIC, lambda _: None, recorder_qos())
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)


def cpu_per_period_us(publisher, message, publications: int, periods: int) -> float:
    """Writer CPU per 1 ms period (us) with ``publications`` messages in each."""
    start = time.process_time_ns()
    for _ in range(periods):
        for _ in range(publications):
            publisher.publish(message)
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
        publisher = node.create_publisher(Vector3Stamped, TOPIC, stream_qos('real_time'))
        deadline = time.monotonic() + 30
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)  # discovery traffic settles
        message = Vector3Stamped()
        figures: dict[int, list[float]] = {0: [], 1: [], 4: []}
        for _ in range(args.repeat):  # interleaved, so that drifts of the host cancel
            for count in figures:
                figures[count].append(cpu_per_period_us(publisher, message, count,
                                                        args.periods))
        medians = {count: statistics.median(values) for count, values in figures.items()}
        for count, values in figures.items():
            print(f'{count} publication(s) per period: writer CPU {medians[count]:6.1f} us per '
                  f"period (runs: {', '.join(f'{v:.0f}' for v in values)})", flush=True)
        print(f'the first publication of a period: {medians[1] - medians[0]:.1f} us; each '
              f'further one: {(medians[4] - medians[1]) / 3:.1f} us', flush=True)
        print(benchlib.core_speed(), flush=True)
    finally:
        peer.kill()
        peer.wait()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
