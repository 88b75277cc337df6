"""A probe at normal priority on one CPU: sleeps 5 ms at a time for SECONDS and prints, every 0.2 s
and at the end, the longest it was kept waiting beyond its sleep so far, s. (run by
test_runaway.py)."""
import os
import sys
import time

os.sched_setaffinity(0, {int(sys.argv[1])})
end = time.monotonic() + float(sys.argv[2])
worst, shown = 0.0, time.monotonic()
print('ready', flush=True)
while time.monotonic() < end:
    before = time.monotonic()
    time.sleep(0.005)
    worst = max(worst, time.monotonic() - before - 0.005)
    if time.monotonic() - shown > 0.2:
        print(worst, flush=True)
        shown = time.monotonic()
print(worst, flush=True)
