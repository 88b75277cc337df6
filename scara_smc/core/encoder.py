"""Incremental joint encoders read by a servo card.

The NSK direct-drive motors give 153600 counts per revolution. The card latches the count at
every sample; joint velocity is the backward difference of counts over the sample period (the
DSP had no tachometers), so it moves in steps of one quantum per period
(2 pi / 153600 rad per 1 ms = 0.0409 rad/s) and that noise is what makes control signals ring.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from scara_smc.core.arithmetic import SCALAR
from scara_smc.core.arm import Vec2


@dataclass(frozen=True)
class Encoder:
    """An encoder of ``counts_per_revolution`` counts per turn."""

    counts_per_revolution: int

    def __post_init__(self) -> None:
        if np.any(np.asarray(self.counts_per_revolution) < 1):  # (arrays: a sweep)
            raise ValueError(f'{self.counts_per_revolution} counts per revolution: must be >= 1')

    @property
    def quantum(self) -> float:
        """Angle of one count, 2 pi / N rad."""
        return 2.0 * math.pi / self.counts_per_revolution

    def counts(self, angle: float, ops=SCALAR) -> int:
        """Count of the nearest encoder line to ``angle`` (rad); error within half a quantum.
        ``ops``: SCALAR for one angle, ARRAY for an array of them (core.arithmetic)."""
        return ops.rint(angle / self.quantum)

    def angle(self, counts: int) -> float:
        """Angle of ``counts``, rad."""
        return counts * self.quantum

    def quantise(self, angle: float) -> float:
        """The angle the encoder reports for a true ``angle``, rad."""
        return self.angle(self.counts(angle))


def backward_difference_velocity(counts: int, previous_counts: int, quantum: float,
                                 period: float) -> float:
    """Velocity a servo card computes, (n_k - n_(k-1)) * quantum / T, rad/s."""
    return (counts - previous_counts) * quantum / period


class JointEncoders:
    """Both joints' encoders as sampled by the servo card every ``period`` seconds.

    ``read(q)`` returns the quantised angles and the backward-difference velocities. The
    previous counts start at the counts of the initial pose, so a resting arm reads zero
    velocity at the first sample. ``ops``: SCALAR for one arm, ARRAY for many (angles and
    counts_per_revolution as arrays, one element per arm).
    """

    def __init__(self, encoder: Encoder, period: float, initial_angles: Vec2,
                 ops=SCALAR) -> None:
        self.encoder = encoder
        self.period = period
        self._ops = ops
        self._previous = (encoder.counts(initial_angles[0], ops),
                          encoder.counts(initial_angles[1], ops))

    def read(self, angles: Vec2, elapsed: float | None = None) -> tuple[Vec2, Vec2]:
        """Sample the encoders at true joint angles ``angles`` (rad).

        ``elapsed`` is the time since the previous sample (s); it defaults to the period and
        differs from it only when samples are not evenly spaced (real-time runs).
        """
        enc, quantum = self.encoder, self.encoder.quantum
        interval = self.period if elapsed is None else elapsed
        counts = (enc.counts(angles[0], self._ops), enc.counts(angles[1], self._ops))
        velocity = (backward_difference_velocity(counts[0], self._previous[0], quantum, interval),
                    backward_difference_velocity(counts[1], self._previous[1], quantum, interval))
        self._previous = counts
        return (enc.angle(counts[0]), enc.angle(counts[1])), velocity
