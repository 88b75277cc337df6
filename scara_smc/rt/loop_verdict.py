"""Did the run's loop hold? The criteria of ``loop_criteria.*`` against what the arm did.

ROS-free. The timing figures are the plant's own (its last /diagnostics values: run.json,
or the same values stored in the bag); the tracking error is measured from the bag, the
trajectory's setpoints against the tip where the plant's own joint states put it
(tools.bag_analysis.tracking_error_max), never from the controller's report of itself: a
process that took the controller's place cannot make a run pass. A run fails its loop when
(real time) fewer commands than ``min_in_time_share`` reached the plant before the next
deadline, more than ``max_missed_periods`` deadlines were missed, more than
``max_torque_off_periods`` periods ran in safe torque off, a runaway watchdog fired, or (any
time mode) the largest tracking error exceeded ``max_tracking_error``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from scara_smc.params.node_parameters import LoopCriteriaValues


@dataclass(frozen=True)
class LoopCriteria:
    min_in_time_share: float
    max_missed_periods: int
    max_torque_off_periods: int
    max_tracking_error_m: float

    @classmethod
    def of(cls, plant_values: Mapping[str, Any]) -> LoopCriteria:
        """From the plant's ``loop_criteria.*`` parameters."""
        criteria = LoopCriteriaValues.from_values(plant_values)
        return cls(criteria.min_in_time_share, criteria.max_missed_periods,
                   criteria.max_torque_off_periods, criteria.max_tracking_error)


def reported_runaways(statuses: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """'node: text' of each loop status (its name -> its values, as on /diagnostics) whose
    node says a runaway watchdog fired ('runaway' set)."""
    return [f"{name.split(':')[0]}: {values['runaway']}" for name, values in statuses.items()
            if values.get('runaway')]


def _number(values: Mapping[str, Any], key: str) -> float | None:
    try:
        return float(values[key])
    except (KeyError, TypeError, ValueError):
        return None


def loop_failures(criteria: LoopCriteria, real_time: bool, plant: Mapping[str, Any],
                  tracking_error_max_m: float | None,
                  runaway: Sequence[str] = ()) -> list[str]:
    """What failed, one phrase each naming the figure and its bound; empty when the loop held.

    ``plant``: its loop status's values (strings as on /diagnostics, or numbers);
    ``tracking_error_max_m``: max_k |x_d(k) - x(q(k))| over the recorded samples, m (None:
    not measured). A figure that is missing fails the criterion that needs it.
    """
    failures = [f'runaway watchdog: {text}' for text in runaway]
    if real_time:
        share = _number(plant, 'in_time_share')
        if share is None or share < criteria.min_in_time_share:
            failures.append('commands in time ' + ('not reported' if share is None else
                            f'{share:.1%}') + f' < {criteria.min_in_time_share:.1%} '
                            '(loop_criteria.min_in_time_share)')
        for key, bound, name in (
                ('missed_periods', criteria.max_missed_periods, 'max_missed_periods'),
                ('torque_off_periods', criteria.max_torque_off_periods,
                 'max_torque_off_periods')):
            value = _number(plant, key)
            if value is None or value > bound:
                failures.append(f"{key.replace('_', ' ')} "
                                + ('not reported' if value is None else f'{value:g}')
                                + f' > {bound} (loop_criteria.{name})')
    error = tracking_error_max_m
    if error is None or not error <= criteria.max_tracking_error_m:  # (NaN fails)
        failures.append('largest tracking error '
                        + ('not measured' if error is None else f'{error * 1e3:.2f} mm')
                        + f' > {criteria.max_tracking_error_m * 1e3:g} mm '
                        '(loop_criteria.max_tracking_error)')
    return failures
