"""Setpoints received ahead of time, looked up by the stamp of the joint state they answer.

The trajectory node publishes position and velocity references as two messages with the same
stamp, a number of samples ahead of the clock. The controller keeps them here and, for each
joint state, takes the setpoint of that state's stamp:

* exact lookup (lock-step): the stamps are exact multiples of the period on both sides, so the
  setpoint of the state's stamp exists or has not arrived yet;
* interpolated lookup (real time): stamps come from different wall clocks; the setpoint is
  linearly interpolated between the two that bracket the stamp, and held at the nearest end
  outside them.
"""
from __future__ import annotations

import bisect
from dataclasses import dataclass

from scara_smc.core.arm import Vec2


@dataclass(frozen=True)
class Setpoint:
    """Desired tip position (m) and velocity (m/s); ``held`` when outside the buffered span."""

    position: Vec2
    velocity: Vec2
    held: bool = False


class SetpointBuffer:
    """Pairs pose and twist messages by stamp (integer ns) and looks them up."""

    def __init__(self) -> None:
        self._partial: dict[int, list] = {}
        self._complete: dict[int, Setpoint] = {}
        self._stamps: list[int] = []  # complete stamps, ascending

    def add_position(self, stamp: int, position: Vec2) -> None:
        self._add(stamp, 0, position)

    def add_velocity(self, stamp: int, velocity: Vec2) -> None:
        self._add(stamp, 1, velocity)

    def _add(self, stamp: int, index: int, value: Vec2) -> None:
        if stamp in self._complete:
            return
        entry = self._partial.setdefault(stamp, [None, None])
        entry[index] = value
        if entry[0] is not None and entry[1] is not None:
            del self._partial[stamp]
            self._complete[stamp] = Setpoint(entry[0], entry[1])
            if not self._stamps or stamp > self._stamps[-1]:
                self._stamps.append(stamp)
            else:
                bisect.insort(self._stamps, stamp)

    def exact(self, stamp: int) -> Setpoint | None:
        """The setpoint stamped exactly ``stamp``, if both its messages have arrived."""
        return self._complete.get(stamp)

    def interpolated(self, stamp: int) -> Setpoint | None:
        """Linear interpolation between the bracketing setpoints (None while empty)."""
        stamps = self._stamps
        if not stamps:
            return None
        i = bisect.bisect_left(stamps, stamp)
        if i < len(stamps) and stamps[i] == stamp:
            return self._complete[stamp]
        if i == 0 or i == len(stamps):
            edge = self._complete[stamps[0] if i == 0 else stamps[-1]]
            return Setpoint(edge.position, edge.velocity, held=True)
        before, after = self._complete[stamps[i - 1]], self._complete[stamps[i]]
        w = (stamp - stamps[i - 1]) / (stamps[i] - stamps[i - 1])
        return Setpoint(_lerp(before.position, after.position, w),
                        _lerp(before.velocity, after.velocity, w))

    def discard_before(self, stamp: int) -> None:
        """Forget setpoints older than ``stamp`` (keeping one before it for interpolation)."""
        i = bisect.bisect_left(self._stamps, stamp) - 1
        if i > 0:
            for old in self._stamps[:i]:
                del self._complete[old]
            del self._stamps[:i]
        for old in [s for s in self._partial if s < stamp]:
            del self._partial[old]


def _lerp(a: Vec2, b: Vec2, w: float) -> Vec2:
    return (a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1]))
