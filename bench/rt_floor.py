"""The machine's floor for the real-time loop: two rclpy processes, nothing else.

A pacer process publishes a JointState on absolute 1 ms deadlines (realtime.DeadlineClock:
sleep in the executor to the guard band, spin on the clock for the rest) and an echo process
answers each one at once; both use the same rclpy, Fast DDS, QoS (reliable, KEEP_LAST 1000),
EventsExecutor and scheduling as the graph's nodes. The pacer counts the answers that arrive
before its next deadline and the round-trip times: the best this machine does for one
state-to-command exchange per period, against which the graph is compared.

Run: .venv/bin/python bench/rt_floor.py [--seconds 10] [--policy fifo|other] [--lock-memory]
     [--pin] [--idle-poll]
Prints one JSON line (share in time, round trip p50/p99/p99.9/max, wake-up lateness, CPU).
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from scara_smc.nodes.ros_env import use_localhost_ros  # noqa: E402
from scara_smc.rt import loop_statistics, process_requests, realtime

PERIOD_NS = 1_000_000
SPIN_MARGIN_NS = 150_000
# the echo's priority is the controller's (just below the pacer's, the plant's)
PRIORITIES = {'pacer': 80, 'echo': 75}


def _cpus(role: str, args) -> tuple[int, ...]:
    """--pin: the pacer where cpus: auto puts the plant, the echo where it puts the rest."""
    if not args.pin:
        return ()
    pacer = process_requests.PACING_NODE
    return process_requests.auto_cpus(pacer if role == 'pacer' else 'controller')


def _node(role: str, args):
    request = realtime.SchedulingRequest(args.policy, PRIORITIES[role], _cpus(role, args),
                                         lock_memory=args.lock_memory,
                                         idle_poll=args.idle_poll,
                                         cpu_time_limit_s=1.0)  # a runaway ends, not starves
    outcome = realtime.apply_scheduling(request)  # before rclpy.init, as the nodes do
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                     reliability=ReliabilityPolicy.RELIABLE)
    rclpy.init()
    node = Node(f'floor_{role}')
    executor = EventsExecutor()
    executor.add_node(node)
    return rclpy, node, executor, qos, JointState, outcome


def echo(args) -> None:
    rclpy, node, executor, qos, JointState, _ = _node('echo', args)
    from rclpy.executors import ExternalShutdownException
    answer = JointState(name=['base_joint', 'elbow_joint'])
    pub = node.create_publisher(JointState, 'floor/command', qos)

    def on_state(msg):
        answer.header.stamp = msg.header.stamp
        answer.effort = msg.position
        pub.publish(answer)

    node.create_subscription(JointState, 'floor/state', on_state, qos)
    end = time.monotonic() + args.seconds + 30.0
    try:
        while time.monotonic() < end and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass


def pacer(args) -> dict:
    rclpy, node, executor, qos, JointState, outcome = _node('pacer', args)
    state = JointState(name=['base_joint', 'elbow_joint'], position=[0.1, 0.2],
                       velocity=[0.0, 0.0], effort=[0.0, 0.0])
    pub = node.create_publisher(JointState, 'floor/state', qos)
    sent = {'index': -1, 'at': 0, 'answered': True}
    counts = {'in_time': 0, 'late': 0}
    rtt = loop_statistics.Histogram()
    wake = loop_statistics.Histogram()

    def on_command(msg):
        index = msg.header.stamp.sec * 1000 + msg.header.stamp.nanosec // 1_000_000
        if index == sent['index'] and not sent['answered']:
            sent['answered'] = True
            counts['in_time'] += 1
            rtt.record((time.monotonic_ns() - sent['at']) * 1e-3)
        else:
            counts['late'] += 1

    node.create_subscription(JointState, 'floor/command', on_command, qos)
    deadline = time.monotonic() + 30.0
    while pub.get_subscription_count() < 1 or node.count_publishers('floor/command') < 1:
        executor.spin_once(timeout_sec=0.05)
        if time.monotonic() > deadline:
            raise SystemExit('rt_floor: the echo process did not connect')
    time.sleep(0.5)
    clock = realtime.DeadlineClock(PERIOD_NS, SPIN_MARGIN_NS)
    clock.start()
    periods = int(args.seconds * 1e9 // PERIOD_NS)
    cpu0 = time.process_time()

    def sleep(seconds):
        executor.spin_once(timeout_sec=seconds)

    for _ in range(periods):
        now = clock.wait(sleep)
        wake.record((now - clock.deadline_ns()) * 1e-3)
        index, _ = clock.advance(now)
        state.header.stamp.sec, ms = divmod(index, 1000)
        state.header.stamp.nanosec = ms * 1_000_000
        sent.update(index=index, at=time.monotonic_ns(), answered=False)
        pub.publish(state)
    cpu = time.process_time() - cpu0
    return {'periods': periods, 'in_time_share': counts['in_time'] / periods,
            'late_answers': counts['late'], 'missed_periods': clock.missed,
            'rtt_p50_us': rtt.percentile(50), 'rtt_p99_us': rtt.percentile(99),
            'rtt_p999_us': rtt.percentile(99.9), 'rtt_max_us': rtt.maximum,
            'wake_late_p99_us': wake.percentile(99), 'wake_late_max_us': wake.maximum,
            'pacer_cpu_share': cpu / args.seconds, 'policy': outcome.policy,
            'priority': outcome.priority, 'memory_locked': outcome.memory_locked}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=10.0)
    parser.add_argument('--policy', choices=['fifo', 'other'], default='fifo')
    parser.add_argument('--lock-memory', action='store_true')
    parser.add_argument('--pin', action='store_true', help='one CPU each, as cpus: auto')
    parser.add_argument('--idle-poll', action='store_true', help='as cpu_idle: poll')
    parser.add_argument('--role', choices=['pacer', 'echo', 'both'], default='both')
    args = parser.parse_args(argv)
    use_localhost_ros(os.environ)
    if args.role == 'echo':
        echo(args)
        return {}
    if args.role == 'pacer':
        result = pacer(args)
        print(json.dumps(result), flush=True)
        return result
    command = [sys.executable, __file__, '--seconds', str(args.seconds), '--policy', args.policy]
    command += ['--lock-memory'] if args.lock_memory else []
    command += ['--pin'] if args.pin else []
    command += ['--idle-poll'] if args.idle_poll else []
    responder = subprocess.Popen(command + ['--role', 'echo'])
    try:
        out = subprocess.run(command + ['--role', 'pacer'], capture_output=True, text=True,
                             timeout=args.seconds + 60)
    finally:
        responder.send_signal(signal.SIGINT)
        responder.wait(timeout=10)
    if out.returncode != 0:
        raise RuntimeError(out.stderr)
    result = json.loads(out.stdout.strip().splitlines()[-1])
    if argv is None:
        print(json.dumps(result))
    return result


if __name__ == '__main__':
    main()
