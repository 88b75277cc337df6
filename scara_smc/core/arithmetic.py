"""The few operations the core needs beyond + - * /, for one arm (floats) or many (arrays).

The plant (dynamics) and the control laws are written once as arithmetic on their inputs and
take one of these two namespaces for what arithmetic cannot do (comparisons that choose,
clipping, trigonometry). SCALAR uses plain floats: for one arm in the 1 ms loop it is an
order of magnitude faster than numpy. ARRAY applies numpy element-wise: one element per arm
of a sweep, all stepped together. SCALAR's operations are plain functions, so a sweep can
also compile the same code for one arm on floats (scara_smc.sim.numba_kernel) and loop over
its runs.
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
    abs = staticmethod(np.abs)
    any = staticmethod(np.any)
    where = staticmethod(np.where)
    sign = staticmethod(np.sign)
    maximum = staticmethod(np.maximum)
    clip = staticmethod(np.clip)
    rint = staticmethod(np.rint)


SCALAR, ARRAY = ScalarArithmetic(), ArrayArithmetic()
