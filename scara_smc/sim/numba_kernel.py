"""The compiled half of scara_smc.sim.compiled (importing it imports numba and compiles, or
loads from the disk cache): the core registered with numba and the loop over runs.

* every function of core.arm and core.dynamics is registered with ``register_jitable``: it
  stays the plain Python function it is, and compiles when compiled code calls it;
* COMPILED (core.arithmetic.CompiledArithmetic, SCALAR's operations but for the
  trigonometry near a known angle) gets a numba type whose methods are its own static
  methods (``ops.where(c, a, b)`` compiles to ScalarArithmetic.where);
* the plant's parameters enter as named tuples with the fields of PlantParameters and
  ArmParameters, which the core reads by attribute as it reads the dataclasses.
"""
from __future__ import annotations

import collections
import dataclasses
import hashlib
import inspect
import os
import tempfile
from pathlib import Path

import numba
import numpy as np
from numba.core import types
from numba.extending import (
    NativeValue,
    models,
    overload_attribute,
    overload_method,
    register_jitable,
    register_model,
    typeof_impl,
    unbox,
)

from scara_smc.core import arithmetic, arm, dynamics
from scara_smc.core.arm import ArmParameters
from scara_smc.core.dynamics import PlantParameters

# the dataclasses' fields as named tuples, which compiled code can build and read
ARM_FIELDS = tuple(f.name for f in dataclasses.fields(ArmParameters))
ArmValues = collections.namedtuple('ArmValues', ARM_FIELDS)  # type: ignore[misc]
PlantValues = collections.namedtuple(  # type: ignore[misc]
    'PlantValues', tuple(f.name for f in dataclasses.fields(PlantParameters)))
TABLE_WIDTH = len(ARM_FIELDS) + 4  # the columns of plant_columns


def plant_columns(plant: PlantParameters) -> tuple:
    """The columns of advance_runs' table (each a float or one value per run): the arm's
    parameters, then coulomb_friction and torque_limits."""
    return (*(getattr(plant.arm, name) for name in ARM_FIELDS),
            *plant.coulomb_friction, *plant.torque_limits)


COMPILED_SOURCES = (*(Path(inspect.getfile(m)) for m in (arithmetic, arm, dynamics)),
                    Path(__file__))


def cache_directory(sources=COMPILED_SOURCES) -> Path:
    """Where compiled code is kept: a folder per digest of the numba version and the
    ``sources`` it is compiled from (the core's modules and this one), so that an edited core
    is compiled again and never served stale; under NUMBA_CACHE_DIR, else
    $XDG_CACHE_HOME/scara_smc/numba (~/.cache by default)."""
    base = os.environ.get('NUMBA_CACHE_DIR') or os.path.join(
        os.environ.get('XDG_CACHE_HOME') or os.path.expanduser('~/.cache'), 'scara_smc',
        'numba')
    digest = hashlib.sha256(numba.__version__.encode())
    for path in sources:
        digest.update(Path(path).read_bytes())
    return Path(base) / digest.hexdigest()[:16]


for _module in (arm, dynamics):
    for _function in vars(_module).values():
        if inspect.isfunction(_function) and _function.__module__ == _module.__name__:
            register_jitable(_function)


class CompiledArithmeticType(types.Type):
    """numba's type of core.arithmetic.COMPILED: no data, only its methods."""

    def __init__(self) -> None:
        super().__init__(name='CompiledArithmetic')


compiled_arithmetic_type = CompiledArithmeticType()


@typeof_impl.register(arithmetic.CompiledArithmetic)
def _typeof_compiled_arithmetic(value, context):
    return compiled_arithmetic_type


register_model(CompiledArithmeticType)(models.OpaqueModel)


@unbox(CompiledArithmeticType)
def _unbox_compiled_arithmetic(typ, obj, c):
    return NativeValue(c.context.get_dummy_value())


@overload_attribute(CompiledArithmeticType, 'one_arm')
def _one_arm(ops):
    value = arithmetic.CompiledArithmetic.one_arm
    return lambda ops: value


def _compile_method(name: str, function) -> None:
    """``ops.name(...)`` in compiled code calls ``function``: a static method of
    CompiledArithmetic, a Python function (registered) or a builtin such as math.cos."""
    if inspect.isfunction(function):
        register_jitable(function)
        arity = function.__code__.co_argcount
    else:
        arity = 1  # math.cos, math.sin, abs, bool, round
    typers = {1: lambda ops, a: lambda ops, a: function(a),
              2: lambda ops, a, b: lambda ops, a, b: function(a, b),
              3: lambda ops, a, b, c: lambda ops, a, b, c: function(a, b, c)}
    if arity not in typers:
        raise TypeError(f'CompiledArithmetic.{name}: {arity} arguments, at most 3 compile')
    typer = typers[arity]
    overload_method(CompiledArithmeticType, name)(typer)  # type: ignore[type-var]


_methods: dict[str, object] = {}
for _class in reversed(arithmetic.CompiledArithmetic.__mro__):  # a subclass's method wins
    _methods.update((name, member.__func__) for name, member in vars(_class).items()
                    if isinstance(member, staticmethod))
for _name, _function in _methods.items():
    _compile_method(_name, _function)


def _advance_runs(ops, table, tip_force, substeps, duration, q1, q2, v1, v2, tau1, tau2):
    """dynamics.advance_joints for every run, the runs in parallel. ``table``: one row of
    plant_columns per run; ``tip_force``: (runs, 2), N. Returns the rows q1, q2, v1, v2
    (rad, rad/s), tau1, tau2 (the applied torques, N m), one column per run."""
    runs = q1.shape[0]
    out = np.empty((6, runs))
    for i in numba.prange(runs):
        row = table[i]
        plant = PlantValues(ArmValues(row[0], row[1], row[2], row[3], row[4]),
                            (row[5], row[6]), (row[7], row[8]), substeps,
                            (tip_force[i, 0], tip_force[i, 1]))
        (out[0, i], out[1, i], out[2, i], out[3, i], out[4, i],
         out[5, i]) = dynamics.advance_joints(ops, plant, tau1[i], tau2[i], q1[i], q2[i],
                                              v1[i], v2[i], duration)
    return out


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    return True


_cache = cache_directory()
_previous_cache = numba.config.CACHE_DIR  # type: ignore[attr-defined]
# read when the cache is attached to the function
numba.config.CACHE_DIR = str(_cache)  # type: ignore[attr-defined]
try:  # compiled in every process when there is nowhere to keep the code
    advance_runs = numba.njit(parallel=True, cache=_writable(_cache))(_advance_runs)
finally:
    numba.config.CACHE_DIR = _previous_cache  # type: ignore[attr-defined]
