"""What a loop measures of itself per period without allocating: a fixed-bin histogram of
latencies or intervals (percentiles, mean, deviation), and the process's CPU per period."""
from __future__ import annotations

import math
import time


class Histogram:
    """Durations in fixed bins (as cyclictest keeps them): O(1) to record, constant memory,
    percentiles in O(bins), whatever the length of the run.

    ``bin_width`` and ``limit`` in the unit of the values (us here); values past ``limit`` go
    into the last bin but the exact maximum, mean and spread are kept.
    """

    def __init__(self, bin_width: float = 5.0, limit: float = 20_000.0) -> None:
        self._width = bin_width
        self._bins = [0] * (int(limit / bin_width) + 1)
        self.count = 0
        self.maximum = -math.inf
        self._sum = 0.0
        self._sum_sq = 0.0

    def record(self, value: float) -> None:
        index = min(max(int(value / self._width), 0), len(self._bins) - 1)
        self._bins[index] += 1
        self.count += 1
        self._sum += value
        self._sum_sq += value * value
        if value > self.maximum:
            self.maximum = value

    @property
    def mean(self) -> float:
        return self._sum / self.count if self.count else math.nan

    @property
    def std(self) -> float:
        if not self.count:
            return math.nan
        return math.sqrt(max(self._sum_sq / self.count - self.mean ** 2, 0.0))

    def percentile(self, p: float) -> float:
        """Upper edge of the bin holding the p-th percentile (an upper bound), capped at the
        maximum."""
        if not self.count:
            return math.nan
        rank = max(math.ceil(p / 100.0 * self.count), 1)
        seen = 0
        for index, n in enumerate(self._bins):
            seen += n
            if seen >= rank:
                return min((index + 1) * self._width, self.maximum)
        return self.maximum


class CpuPerPeriod:
    """CPU time the whole process (every thread: the loop's, DDS's) used per period, us.

    ``mark(periods)`` at the same point of each period records the process's CPU time since
    the last mark divided by the periods it covered (CLOCK_PROCESS_CPUTIME_ID: about 1 us a
    call); ``figures()`` gives median and 99th percentile for /diagnostics and run.json.
    """

    def __init__(self) -> None:
        self._histogram = Histogram(bin_width=5.0)
        self._last_ns: int | None = None

    def mark(self, periods: int = 1) -> None:
        now = time.process_time_ns()
        if self._last_ns is not None and periods > 0:
            self._histogram.record((now - self._last_ns) * 1e-3 / periods)
        self._last_ns = now

    def figures(self) -> dict[str, float]:
        h = self._histogram
        if not h.count:
            return {}
        return {'cpu_per_period_p50_us': h.percentile(50),
                'cpu_per_period_p99_us': h.percentile(99),
                'cpu_per_period_mean_us': h.mean}
