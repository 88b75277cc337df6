"""Cartesian-space control laws: the paper's chattering-free sliding-mode law and baselines.

All laws read what the DSP read: quantised joint angles and encoder-differenced joint
velocities, plus the desired tip position and velocity. They return the task-space force F
(saturated per axis at ``force_limit``) and the joint torques tau = J(q)^T F (eq. 26).

==========================  =============================================================
``chattering_free_smc``     F(k) = sat[F(k-1) + Mn K (D sigma + sigma')]     (eqs. 17, 56-59)
``sign_smc``                F = Mn (x_d'' + G1 e') + eta sign(sigma)          (Slotine-Sastry)
``boundary_layer_smc``      F = Mn (x_d'' + G1 e') + eta sat(sigma / phi)     (Slotine 1984)
``cartesian_pd``            F = Kp e + Kd e'
``computed_torque``         F = L(q) (x_d'' + Kd e' + Kp e) + L(q) (J M^-1 c - J' q')
==========================  =============================================================

sigma = G1 e + e' (eq. 53) throughout; Mn is the diagonal nominal inertia of eq. (57); x_d''
is the backward difference of the velocity reference (zero at the first sample).

Each law is a module of this package that sets ``LAW`` to a class of the ControlLaw shape:
its ``Gains`` dataclass, whose fields declare its parameters ``<law>.<field>`` (see
``gains``), one constructor signature, and its state kept outside it, as in
python-control's ``update(t, x, u, params)`` systems. ``step`` is arithmetic on its inputs,
so one law's code serves the servo loop (floats, SCALAR) and a sweep of many runs at once
(arrays, ARRAY). A law of another Python package is found through the entry point group
``scara_smc.laws`` (name = module:Class). Nothing here lists the laws: a new law is its
module plus its values (docs/architecture.md, "Adding a law").
"""
from __future__ import annotations

import importlib
import importlib.metadata
import math
import pkgutil
from dataclasses import fields
from functools import lru_cache
from typing import Any, ClassVar, Protocol

from scara_smc.core.arithmetic import SCALAR
from scara_smc.core.arm import Vec2, joint_trig
from scara_smc.core.laws.terms import ControlOutput, LawInputs, LawModel

__all__ = ['ControlLaw', 'ControlOutput', 'Controller', 'LawFailure', 'LawInputs', 'LawModel',
           'checked_step', 'laws']


class ControlLaw(Protocol):
    """What every law is: built from the model and its gains, stepped with explicit state."""

    Gains: ClassVar[type]
    # (RMS, max) of |e| (m) the law stays within on the paper's experiment with its
    # configured values: the bound its tests hold it to (docs/experiments.md, the comparison)
    tracking_bound: ClassVar[tuple[float, float]]
    model: LawModel
    gains: Any

    def __init__(self, model: LawModel, gains: Any) -> None: ...

    def initial_state(self) -> Any:
        """The state before the first sample."""

    def step(self, state: Any, inputs: LawInputs, ops=SCALAR) -> tuple[ControlOutput, Any]:
        """One sample: the output and the next state (``ops``: SCALAR or ARRAY)."""


ENTRY_POINT_GROUP = 'scara_smc.laws'


@lru_cache(maxsize=None)
def laws() -> dict[str, type[ControlLaw]]:
    """Every law by name, in alphabetical order: this package's modules (the module's name)
    and the ``scara_smc.laws`` entry points of installed packages (the entry point's name).
    ValueError when a name is taken twice or an entry point's object is not a law."""
    found = {}
    for module in pkgutil.iter_modules(__path__):
        law = getattr(importlib.import_module(f'{__name__}.{module.name}'), 'LAW', None)
        if law is not None:
            found[module.name] = law
    for entry in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        where = f"entry point '{entry.name} = {entry.value}' ({ENTRY_POINT_GROUP})"
        if entry.name in found:
            raise ValueError(f'{where}: a law named {entry.name!r} exists already')
        law = entry.load()
        law = getattr(law, 'LAW', law)  # a module that sets LAW, or the class itself
        if not (isinstance(getattr(law, 'Gains', None), type) and callable(
                getattr(law, 'step', None)) and callable(getattr(law, 'initial_state', None))):
            raise ValueError(f'{where}: not a law (a class with Gains, initial_state and '
                             'step, as scara_smc.core.laws.ControlLaw)')
        found[entry.name] = law
    return dict(sorted(found.items()))


class LawFailure(ValueError):
    """A control law that raised, or returned something else than a ControlOutput of finite
    pairs: the message names the law, the sample and what was wrong, in one line."""


_OUTPUT_FIELDS = tuple(f.name for f in fields(ControlOutput))


def _output_problem(out: Any, ops) -> str | None:
    """What is wrong with a law's output (None: a ControlOutput whose every field is a pair
    of finite numbers, or with ARRAY of arrays of finite numbers, one per run)."""
    if not isinstance(out, ControlOutput):
        return f'returned {type(out).__name__}, not a ControlOutput'
    for name in _OUTPUT_FIELDS:
        value = getattr(out, name)
        try:
            first, second = value
            if ops is SCALAR:
                finite = math.isfinite(first) and math.isfinite(second)
            else:
                import numpy as np  # noqa: PLC0415 (arrays come with numpy)
                bad = ~(np.isfinite(first) & np.isfinite(second))
                if np.any(bad):
                    runs = np.flatnonzero(np.broadcast_to(bad, np.shape(bad) or (1,)))
                    return (f'{name} is not finite in {len(runs)} run(s) (the first: run '
                            f'{int(runs[0])})')
                finite = True
        except (TypeError, ValueError):
            return f'{name} is not a pair of numbers: {str(value)[:80]}'
        if not finite:
            return f'{name} is not finite: ({first}, {second})'
    return None


def checked_step(law: ControlLaw, name: str, state: Any, inputs: LawInputs, sample: int,
                 ops=SCALAR) -> tuple[ControlOutput, Any]:
    """``law.step`` at ``sample``, its output checked: LawFailure when the law raises or
    returns anything but finite pairs (what drives the plant is never NaN, inf or
    misshapen)."""
    try:
        out, state = law.step(state, inputs, ops)
    except Exception as error:  # noqa: BLE001 (any law's error: one line naming it)
        raise LawFailure(f"control law '{name}' raised at sample {sample}: "
                         f'{type(error).__name__}: {str(error)[:200]}') from error
    problem = _output_problem(out, ops)
    if problem:
        raise LawFailure(f"control law '{name}' at sample {sample}: {problem}")
    return out, state


class Controller:
    """A law with its state, one sample at a time on floats (the controller node and the
    simulator), its output checked (checked_step: LawFailure). Setting ``gains`` takes
    effect at the next sample; the state is kept."""

    def __init__(self, law: ControlLaw, name: str | None = None) -> None:
        self.law = law
        self.name = name or type(law).__name__
        self.reset()

    @property
    def model(self) -> LawModel:
        return self.law.model

    @property
    def gains(self):
        return self.law.gains

    @gains.setter
    def gains(self, gains) -> None:
        self.law.gains = gains

    def reset(self) -> None:
        """Forget the law's state (start of an experiment)."""
        self._state = self.law.initial_state()
        self._sample = 0

    def update(self, q: Vec2, qd: Vec2, desired_position: Vec2, desired_velocity: Vec2,
               elapsed: float | None = None) -> ControlOutput:
        """One sample from measured joints q (rad), qd (rad/s) and the setpoint; ``elapsed``
        is the time since the previous sample (s, the T of eq. 59), by default the period."""
        inputs = LawInputs(joint_trig(q), qd, desired_position, desired_velocity,
                           self.law.model.period if elapsed is None else elapsed)
        out, self._state = checked_step(self.law, self.name, self._state, inputs, self._sample)
        self._sample += 1
        return out
