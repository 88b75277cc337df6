"""A node paced by the runtime's spin loop whose every period takes one and a half periods
of work, as a plant's would on a host too slow for its period: no period ever leaves time
to wait in. Its parameter services must still answer. It ends by itself after SECONDS.
(run by test_realtime.py)."""
import sys
import threading
import time

import rclpy
from rclpy.node import Node

from scara_smc.nodes import runtime
from scara_smc.rt.realtime import DeadlineClock

PERIOD_NS = 1_000_000
seconds = float(sys.argv[1])


class OverrunningLoop(Node):
    exit_code = 0
    finalized = False

    def __init__(self) -> None:
        super().__init__('overrunning_loop')
        self.declare_parameter('period_ns', PERIOD_NS)
        self.end = time.monotonic() + seconds
        self.deadline_clock = DeadlineClock(PERIOD_NS, spin_margin_ns=0)
        self.deadline_clock.start()

    def on_deadline(self, now_ns: int) -> None:
        self.deadline_clock.advance(now_ns)
        work_end = time.monotonic_ns() + 3 * PERIOD_NS // 2
        while time.monotonic_ns() < work_end:
            pass
        if time.monotonic() > self.end:
            rclpy.shutdown()


rclpy.init()
node = OverrunningLoop()
print('ready', flush=True)
sys.exit(runtime._spin([node], threading.Event()))
