"""Laws of another package that misbehave from sample START on, each in its own way: a NaN
force, an infinite torque, an exception of their own, a torque of three values (registered
as ``scara_smc.laws`` entry points by test_bounded_inputs.py)."""
from __future__ import annotations

import math
from dataclasses import replace

from throwaway_law import ThrowawayPd

from scara_smc.core.arithmetic import SCALAR

START = 50  # the first sample that goes wrong: the arm has moved by then


class Misbehaving(ThrowawayPd):
    """The throwaway PD law, then from START on what ``misbehave`` makes of its output."""

    def initial_state(self):
        return super().initial_state(), 0

    def step(self, state, inputs, ops=SCALAR):
        inner, sample = state
        out, inner = super().step(inner, inputs, ops)
        if sample >= START:
            out = self.misbehave(out)
        return out, (inner, sample + 1)

    def misbehave(self, out):
        raise NotImplementedError


class NanForce(Misbehaving):
    def misbehave(self, out):
        return replace(out, force=(math.nan, out.force[1]))


class InfiniteTorque(Misbehaving):
    def misbehave(self, out):
        return replace(out, torque=(out.torque[0], math.inf))


class Raising(Misbehaving):
    def misbehave(self, out):
        raise ZeroDivisionError('the law divided by zero')


class Misshapen(Misbehaving):
    def misbehave(self, out):
        return replace(out, torque=(1.0, 2.0, 3.0))
