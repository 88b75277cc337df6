"""Straight-line Cartesian path with "1 - cos" speed ramps (paper Section IV, Figs. 4-5).

The tip moves from ``start`` to ``end`` along the straight line. Its path speed is::

    ramp up    0  <= t < t1:  v(t) = V/2 (1 - cos(pi t / t1))
    cruise     t1 <= t < t2:  v(t) = V
    ramp down  t2 <= t < t3:  v(t) = V/2 (1 + cos(pi (t - t2) / (t3 - t2)))
    hold       t3 <= t:       v(t) = 0 (the tip rests at ``end``)

so velocity and acceleration are continuous and the acceleration is zero at t = 0: the
commanded force does not jump at the start. The peak speed follows from the path length L:
``V = L / (t2 - t1 + (t1 + t3 - t2) / 2)``. Before t = 0 the tip rests at ``start``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from scara_smc.core.arm import Vec2

ZERO_LENGTH = 'the path has zero length'
# relative tolerance of a duration that is a whole number of periods
WHOLE_PERIODS_TOLERANCE = 1e-6


def whole_periods(period: float, duration: float) -> int | None:
    """duration / period when it is a whole number (>= 1), else None: the run of a path of
    ``duration`` s has that many periods, samples k = 0..N."""
    periods = duration / period
    count = round(periods)
    if count < 1 or abs(periods - count) > WHOLE_PERIODS_TOLERANCE * max(1.0, periods):
        return None
    return count


@dataclass(frozen=True)
class PathSample:
    """Desired tip position (m), velocity (m/s) and acceleration (m/s^2) at one instant."""

    position: Vec2
    velocity: Vec2
    acceleration: Vec2


@dataclass(frozen=True)
class StraightLinePath:
    """Line from ``start`` to ``end`` (m) with the four phase durations in seconds."""

    start: Vec2
    end: Vec2
    ramp_up_duration: float
    cruise_duration: float
    ramp_down_duration: float
    hold_duration: float

    def __post_init__(self) -> None:
        for name in ('ramp_up_duration', 'ramp_down_duration'):
            if not getattr(self, name) > 0.0:
                raise ValueError(f'{name} {getattr(self, name)}: must be > 0 s')
        for name in ('cruise_duration', 'hold_duration'):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f'{name} {getattr(self, name)}: must be >= 0 s')
        if self.length == 0.0:
            raise ValueError(f'end {list(self.end)} equals start: {ZERO_LENGTH}')

    @property
    def length(self) -> float:
        """Path length, m."""
        return math.hypot(self.end[0] - self.start[0], self.end[1] - self.start[1])

    @property
    def motion_duration(self) -> float:
        """Time from start of motion to rest at ``end``, s."""
        return self.ramp_up_duration + self.cruise_duration + self.ramp_down_duration

    @property
    def duration(self) -> float:
        """Whole experiment: motion plus hold, s."""
        return self.motion_duration + self.hold_duration

    @property
    def peak_speed(self) -> float:
        """Cruise speed V, m/s."""
        return self.length / (self.cruise_duration
                              + 0.5 * (self.ramp_up_duration + self.ramp_down_duration))

    def progress(self, t: float) -> tuple[float, float, float]:
        """Arc length s (m), speed s' (m/s) and s'' (m/s^2) along the path at time t (s)."""
        v = self.peak_speed
        t1 = self.ramp_up_duration
        t2 = t1 + self.cruise_duration
        t3 = t2 + self.ramp_down_duration
        if t <= 0.0:
            return 0.0, 0.0, 0.0
        if t < t1:
            w = math.pi / t1
            return (0.5 * v * (t - math.sin(w * t) / w), 0.5 * v * (1.0 - math.cos(w * t)),
                    0.5 * v * w * math.sin(w * t))
        s1 = 0.5 * v * t1
        if t < t2:
            return s1 + v * (t - t1), v, 0.0
        s2 = s1 + v * (t2 - t1)
        if t < t3:
            w = math.pi / (t3 - t2)
            tau = t - t2
            return (s2 + 0.5 * v * (tau + math.sin(w * tau) / w),
                    0.5 * v * (1.0 + math.cos(w * tau)), -0.5 * v * w * math.sin(w * tau))
        return self.length, 0.0, 0.0

    def sample(self, t: float) -> PathSample:
        """Desired position, velocity and acceleration of the tip at time t (s)."""
        s, sd, sdd = self.progress(t)
        length = self.length
        ux = (self.end[0] - self.start[0]) / length
        uy = (self.end[1] - self.start[1]) / length
        return PathSample((self.start[0] + s * ux, self.start[1] + s * uy),
                          (sd * ux, sd * uy), (sdd * ux, sdd * uy))


def closest_approach_to_base(start: Vec2, end: Vec2) -> float:
    """Smallest distance from the base axis to any point of the segment start-end, m."""
    (ax, ay), (bx, by) = start, end
    dx, dy = bx - ax, by - ay
    lam = min(max(-(ax * dx + ay * dy) / (dx * dx + dy * dy), 0.0), 1.0)
    return math.hypot(ax + lam * dx, ay + lam * dy)


def point_reach_problem(point: Vec2, link1_length: float, link2_length: float,
                        margin: float) -> str | None:
    """What keeps ``point`` from lying ``margin`` metres inside the reachable annulus
    |L1 - L2| <= r <= L1 + L2, or None. Its two boundary circles are the singular
    configurations q2 = pi and q2 = 0, where J loses rank and Lambda is unbounded."""
    inner = abs(link1_length - link2_length) + margin
    outer = link1_length + link2_length - margin
    r = math.hypot(*point)
    if r > outer:
        return f'radius {r:.4f} m exceeds the reach L1 + L2 - margin = {outer:.4f} m'
    if r < inner:
        return (f'radius {r:.4f} m is inside |L1 - L2| + margin = {inner:.4f} m '
                '(near the folded singularity q2 = pi)')
    return None


def line_reach_problem(start: Vec2, end: Vec2, link1_length: float, link2_length: float,
                       margin: float) -> str | None:
    """What keeps the segment between two reachable end points (start != end) from staying
    ``margin`` metres outside the inner circle of the annulus, or None."""
    inner = abs(link1_length - link2_length) + margin
    closest = closest_approach_to_base(start, end)
    if closest < inner:
        return (f'the line passes {closest:.4f} m from the base, inside |L1 - L2| + margin = '
                f'{inner:.4f} m (near the folded singularity q2 = pi)')
    return None

