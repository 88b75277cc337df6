"""Plant-side scenarios the controller is not told about: tip forces and measurement delay."""
from __future__ import annotations

import collections
import dataclasses
import math
from dataclasses import dataclass
from typing import Generic, TypeVar

from scara_smc.core.arm import Vec2
from scara_smc.core.dynamics import PlantParameters

PROFILES = ('constant', 'step', 'sinusoid')
T = TypeVar('T')


@dataclass(frozen=True)
class TipDisturbance:
    """External force the environment applies to the tip, N (base_link frame)::

        constant:  F_ext(t) = A
        step:      F_ext(t) = A for t >= t0, else 0
        sinusoid:  F_ext(t) = A sin(2 pi f (t - t0)) for t >= t0, else 0

    It is held over each servo period (sampled at the period's start), like the torque.
    """

    amplitude: Vec2
    profile: str = 'constant'
    start: float = 0.0
    frequency: float = 0.0

    def __post_init__(self) -> None:
        if self.profile not in PROFILES:
            raise ValueError(f"profile {self.profile!r}: allowed: {', '.join(PROFILES)}")

    def force(self, t: float) -> Vec2:
        """F_ext(t), N."""
        if self.profile == 'constant':
            return self.amplitude
        if t < self.start:
            return (0.0, 0.0)
        if self.profile == 'step':
            return self.amplitude
        s = math.sin(2.0 * math.pi * self.frequency * (t - self.start))
        return (self.amplitude[0] * s, self.amplitude[1] * s)

    def acting_on(self, plant: PlantParameters, t: float) -> PlantParameters:
        """The plant with the tip force of time t (s) held."""
        force = self.force(t)
        if force is plant.tip_force or (isinstance(force[0], float) and force == plant.tip_force):
            return plant
        return dataclasses.replace(plant, tip_force=force)


class DelayLine(Generic[T]):
    """Hands back what was pushed ``samples`` pushes ago (the first value until then)."""

    def __init__(self, samples: int) -> None:
        if samples < 0:
            raise ValueError(f'delay of {samples} samples: must be >= 0')
        self._samples = samples
        self._queue: collections.deque[T] = collections.deque()

    def push(self, value: T) -> T:
        if self._samples == 0:
            return value
        if not self._queue:
            self._queue.extend([value] * self._samples)
        self._queue.append(value)
        return self._queue.popleft()
