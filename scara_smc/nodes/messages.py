"""Stamps and the checks of received messages."""
from __future__ import annotations

import math
from typing import Iterable

from builtin_interfaces.msg import Time


def to_time(ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def to_ns(stamp: Time) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class MessageError(ValueError):
    """A received message cannot be used; the text says why."""


def ordered_joint_values(names: Iterable[str], values: Iterable[float],
                         joint_names: list[str], field: str) -> tuple[float, ...]:
    """The values of a JointState field in ``joint_names`` order; MessageError if unusable."""
    names, values = list(names), list(values)
    if len(values) != len(names):
        raise MessageError(f'{len(names)} names but {len(values)} {field} values')
    if any(names.count(joint) > 1 for joint in joint_names):
        raise MessageError(f'joint names {names} repeat a joint')
    try:
        ordered = tuple(values[names.index(joint)] for joint in joint_names)
    except ValueError:
        raise MessageError(f'joint names {names} do not contain {joint_names}') from None
    return finite_values(ordered, field)


def finite_values(values: tuple[float, ...], field: str) -> tuple[float, ...]:
    """``values`` if every one is finite; MessageError naming ``field`` otherwise."""
    if not all(math.isfinite(v) for v in values):
        raise MessageError(f'non-finite {field}: {values}')
    return values


def checked_setpoint(frame_id: str, expected_frame: str, x: float, y: float) -> tuple[float, float]:
    """A setpoint vector in the expected frame with finite values; MessageError otherwise."""
    if frame_id != expected_frame:
        raise MessageError(f"setpoint in frame '{frame_id}', expected '{expected_frame}'")
    if not (math.isfinite(x) and math.isfinite(y)):
        raise MessageError(f'non-finite setpoint ({x}, {y})')
    return (x, y)
