"""A real-time process with its watchdog that spins on one CPU for at most SECONDS (bounded,
whatever happens), then prints its policy and what the watchdog reported. (run by
test_runaway.py)."""
import json
import os
import sys
import time

from scara_smc.rt.runaway import RunawayBudget, RunawayWatchdog

cpu, seconds, window = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
os.sched_setaffinity(0, {cpu})
os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(80))
watchdog = RunawayWatchdog.start('spinner', RunawayBudget(0.9, window, window / 10))
watchdog.arm()
time.sleep(0.3)  # the probe starts meanwhile
end = time.monotonic() + seconds
while time.monotonic() < end:
    pass
print(json.dumps({'policy': os.sched_getscheduler(0), 'report': watchdog.tripped()}))
