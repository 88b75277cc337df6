"""A real-time process that never blocks on one CPU (FIRST) and another on the other CPUs, for
SECONDS at most; on a host slowed down 6x each gets a sixth of its CPU, so the watched one stays
below its budget and below what UnblockedThreads looks at, yet with the slow host's spinners
they leave nothing to normal processes: only the canary sees it. (Processes, not threads: Python
threads of one process cannot all run at once.) (run by test_runaway.py)."""
import json
import os
import sys
import time

from scara_smc.rt.runaway import RunawayBudget, RunawayWatchdog

seconds = float(sys.argv[1])
cpus = sorted(os.sched_getaffinity(0))
os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(80))
end = time.monotonic() + seconds
others = []
for cpu in cpus[1:]:
    pid = os.fork()
    if pid == 0:
        os.sched_setaffinity(0, {cpu})
        while time.monotonic() < end:
            pass
        os._exit(0)
    others.append(pid)
watchdog = RunawayWatchdog.start('starving', RunawayBudget(0.6, 0.2, 0.02, 0.2, 0.25))
watchdog.arm()
os.sched_setaffinity(0, {cpus[0]})
while time.monotonic() < end and watchdog.tripped() is None:
    pass
for pid in others:
    os.kill(pid, 9)
    os.waitpid(pid, 0)
print(json.dumps(watchdog.tripped()))
