"""What the small things in a 1 kHz rclpy loop cost: timers, and logging.

1. CPU share of a process that only spins empty 1 kHz timers (1 and 3 of them), on the
   EventsExecutor and on the SingleThreadedExecutor, both driven by spin_once as the nodes
   are.
2. Microseconds per call of rclpy's logger (printed to a file), the same call throttled,
   and a held call of the nodes' RateLimitedLog.
3. The pause of a full cyclic garbage collection in a process holding the three nodes of the
   graph, before and after gc.freeze() (what run_nodes does once the nodes are built).

Run: .venv/bin/python bench/loop_costs.py [--seconds 3]
"""
from __future__ import annotations

import argparse
import gc
import os
import tempfile
import time

import benchlib
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

from scara_smc.nodes.diagnostics import RateLimitedLog


def timer_cpu(executor_type, timers: int, seconds: float) -> tuple[float, float]:
    """(callbacks per second, CPU share of a core) with ``timers`` empty 1 kHz timers."""
    node = Node('bench_timers')
    ticks = [0]

    def tick() -> None:
        ticks[0] += 1

    for _ in range(timers):
        node.create_timer(0.001, tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
    executor = executor_type()
    executor.add_node(node)
    start, cpu = time.monotonic(), time.process_time()
    while time.monotonic() - start < seconds:
        executor.spin_once(timeout_sec=0.1)
    wall, cpu = time.monotonic() - start, time.process_time() - cpu
    executor.remove_node(node)
    node.destroy_node()
    return ticks[0] / wall, cpu / wall


def per_call_us(call, repeats: int = 300) -> float:
    start = time.perf_counter()
    for _ in range(repeats):
        call()
    return (time.perf_counter() - start) / repeats * 1e6


def full_collection_ms(repeats: int = 5) -> float:
    best = float('inf')
    for _ in range(repeats):
        started = time.perf_counter()
        gc.collect()
        best = min(best, time.perf_counter() - started)
    return best * 1e3


def gc_pauses() -> tuple[int, float, float]:
    """(objects tracked, full collection ms before freeze, after freeze) with the graph built."""
    from scara_smc.nodes.composed import graph
    nodes = [node_type() for node_type in graph()]
    tracked = len(gc.get_objects())
    before = full_collection_ms()
    gc.freeze()
    after = full_collection_ms()
    gc.unfreeze()
    for node in nodes:
        node.destroy_node()
    return tracked, before, after


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=3.0)
    args = parser.parse_args()
    print(f'machine: {benchlib.machine()}')
    print(benchlib.core_speed(), flush=True)
    rclpy.init()
    try:
        for name, executor_type in (('EventsExecutor', EventsExecutor),
                                    ('SingleThreadedExecutor', SingleThreadedExecutor)):
            for timers in (1, 3):
                rate, share = timer_cpu(executor_type, timers, args.seconds)
                print(f'{name:23s} {timers} empty 1 kHz timer(s): {rate:6.0f} callbacks/s, '
                      f'CPU {share:4.0%} of a core = {share / rate * 1e6:4.0f} us per callback')
        # the log lines go to a file, as in a node started by experiment
        with tempfile.TemporaryFile('w') as sink:
            saved = os.dup(2)
            os.dup2(sink.fileno(), 2)
            try:
                node = Node('bench_logging')
                logger = node.get_logger()
                plain = per_call_us(lambda: logger.info('a loop event'))
                throttled = per_call_us(
                    lambda: logger.info('a loop event', throttle_duration_sec=60.0))
                limited = RateLimitedLog(logger, interval=60.0)
                held = per_call_us(lambda: limited('info', 'event', 'a loop event'))
                node.destroy_node()
            finally:
                os.dup2(saved, 2)
                os.close(saved)
        print(f'rclpy logger.info:                      {plain:7.1f} us per call')
        print(f'rclpy logger.info, throttled (held):    {throttled:7.1f} us per call')
        print(f'RateLimitedLog (held):                  {held:7.1f} us per call')
        tracked, before, after = gc_pauses()
        print(f'full GC pause with the graph built ({tracked} objects): {before:5.2f} ms; '
              f'after gc.freeze(): {after:5.2f} ms')
    finally:
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
