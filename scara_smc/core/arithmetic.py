"""The few operations the core needs beyond + - * /, for one arm (floats) or many (arrays).

The plant (dynamics) and the control laws are written once as arithmetic on their inputs and
take one of these two namespaces for what arithmetic cannot do (comparisons that choose,
clipping, trigonometry). SCALAR uses plain floats: for one arm in the 1 ms loop it is an
order of magnitude faster than numpy. ARRAY applies numpy element-wise: one element per arm
of a sweep, all stepped together. SCALAR's operations are plain functions, so a sweep can
also compile the same code for one arm on floats (scara_smc.sim.numba_kernel) and loop over
its runs, with CompiledArithmetic: the same operations, but for the trigonometry of angles
that lie close to one whose cos and sin are known.
"""
from __future__ import annotations

import math

import numpy as np


class ScalarArithmetic:
    """Plain-float operations (the servo loop: one arm, no numpy overhead)."""

    one_arm = True  # every value is one float: a choice between values may branch

    cos = staticmethod(math.cos)
    sin = staticmethod(math.sin)
    abs = staticmethod(abs)
    any = staticmethod(bool)

    @staticmethod
    def shifted_trig(trig, angle, shifted):
        """(cos, sin) of ``shifted`` (rad), an angle near ``angle`` whose (cos, sin) are
        ``trig``. Here: computed afresh (a call to math.cos costs less than a polynomial
        in the interpreter)."""
        return math.cos(shifted), math.sin(shifted)

    @staticmethod
    def where(condition, a, b):
        return a if condition else b

    @staticmethod
    def sign(x):
        """1.0, -1.0 or 0.0."""
        return 1.0 if x > 0.0 else -1.0 if x < 0.0 else 0.0

    @staticmethod
    def maximum(a, b):
        return a if a > b else b

    @staticmethod
    def clip(x, low, high):
        """x limited to [low, high]."""
        return min(max(x, low), high)

    rint = staticmethod(round)  # nearest integer, halves to even (as numpy's rint)


class ArrayArithmetic:
    """Element-wise numpy operations (many arms stepped together, one per array element)."""

    one_arm = False

    cos = staticmethod(np.cos)
    sin = staticmethod(np.sin)

    @staticmethod
    def shifted_trig(trig, angle, shifted):
        """(cos, sin) of the angles ``shifted`` (rad), computed afresh (as in SCALAR)."""
        return np.cos(shifted), np.sin(shifted)

    abs = staticmethod(np.abs)
    any = staticmethod(np.any)
    where = staticmethod(np.where)
    sign = staticmethod(np.sign)
    maximum = staticmethod(np.maximum)
    clip = staticmethod(np.clip)
    rint = staticmethod(np.rint)


# |shift| up to which CompiledArithmetic.shifted_trig sums the series, rad: their first terms
# left out, 0.1^10 / 10! and 0.1^11 / 11!, are below 3e-17
SHIFT_SERIES_LIMIT = 0.1


class CompiledArithmetic(ScalarArithmetic):
    """ScalarArithmetic for compiled code (scara_smc.sim.numba_kernel). There a call to cos or
    sin costs about 10 ns and a few multiplications 1-2 ns, so the cos and sin of an angle
    near a known one come from the angle-addition formulas."""

    @staticmethod
    def shifted_trig(trig, angle, shifted):
        """(cos, sin) of ``shifted`` from ``trig`` = (cos, sin) of ``angle``, rad::

            cos(a + d) = cos a cos d - sin a sin d,  sin(a + d) = sin a cos d + cos a sin d

        with d = shifted - angle and cos d, sin d their Taylor series to d^8 and d^9
        (|d| <= SHIFT_SERIES_LIMIT; beyond it, math.cos and math.sin). Equal to those to
        rounding: a few units in the last place."""
        d = shifted - angle
        if abs(d) > SHIFT_SERIES_LIMIT:
            return math.cos(shifted), math.sin(shifted)
        d2 = d * d
        cos_d = 1.0 - d2 * (1.0 / 2.0 - d2 * (1.0 / 24.0 - d2 * (1.0 / 720.0
                                                                  - d2 / 40320.0)))
        sin_d = d * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0 - d2 * (1.0 / 5040.0
                                                                       - d2 / 362880.0))))
        cos_a, sin_a = trig
        return cos_a * cos_d - sin_a * sin_d, sin_a * cos_d + cos_a * sin_d


SCALAR, ARRAY, COMPILED = ScalarArithmetic(), ArrayArithmetic(), CompiledArithmetic()
