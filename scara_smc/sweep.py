"""Gain sweeps: many closed-loop runs of the experiment stepped together in numpy arrays.

Every run shares the plant, path and encoder of the parameter values and has its own gains.
The plant (dynamics.step_arrays), the encoder arithmetic and the law formulas
(control.chattering_free_force, control.sliding_mode_force) are the same functions the
one-run simulator uses, applied element-wise, so a run of the sweep is the run simulate()
makes with those gains (up to the last bit of numpy's trigonometry).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from scara_smc import build
from scara_smc.core import dynamics
from scara_smc.core.arm import forward_kinematics_from_trig, joint_torque
from scara_smc.core.control import (
    ReferenceAcceleration, chattering_free_force, sliding_mode_force, sliding_surface,
    tracking_state_from_trig)
from scara_smc.core.encoder import backward_difference_velocity

SWEPT_LAWS = ('chattering_free_smc', 'sign_smc', 'boundary_layer_smc')


@dataclass
class SweepResult:
    """Per run (arrays of shape (runs,)): RMS and max Cartesian error of the true tip (m),
    torque total variation per second summed over both joints (N m/s)."""

    gains: dict[str, np.ndarray]
    rms_error: np.ndarray
    max_error: np.ndarray
    torque_variation: np.ndarray


def _trig(q1, q2):
    q12 = q1 + q2
    return np.cos(q1), np.sin(q1), np.cos(q12), np.sin(q12)


def sweep(values: Mapping[str, Mapping[str, Any]], law: str, gains: Mapping[str, np.ndarray],
          progress: Callable[[int, int], None] | None = None) -> SweepResult:
    """Run the experiment once per row of ``gains``.

    ``gains`` maps each gain name of ``law`` (e.g. 'update_gain') to an array of shape
    (runs, 2); gains not given keep their values from ``values['controller']``.
    """
    if law not in SWEPT_LAWS:
        raise ValueError(f'sweep: law {law!r} not supported; choose from {SWEPT_LAWS}')
    plant_values, path_values = values['plant'], values['trajectory']
    controller = values['controller']
    runs = len(next(iter(gains.values())))
    base = build.law_gains(controller, law)
    g = {name: np.broadcast_to(np.asarray(gains.get(name, getattr(base, name)), float),
                               (runs, 2)) for name in base.__dataclass_fields__}
    axis = {name: (value[:, 0], value[:, 1]) for name, value in g.items()}
    plant = build.plant_parameters(plant_values)
    disturbance = build.tip_disturbance(plant_values)
    delay = build.measurement_delay(plant_values)
    arm = build.arm_parameters(controller)
    mn = build.nominal_inertia(controller)
    line = build.path(path_values)
    period = plant_values['period']
    encoder = build.encoder(plant_values)
    quantum = encoder.quantum
    samples = build.sample_count(path_values['period'], line.duration) + 1

    start = build.initial_state(plant_values)
    q1, q2 = np.full(runs, start.q[0]), np.full(runs, start.q[1])
    v1, v2 = np.zeros(runs), np.zeros(runs)
    counts = (np.rint(q1 / quantum), np.rint(q2 / quantum))
    force = (np.zeros(runs), np.zeros(runs))
    previous_sigma = None
    reference_acceleration = ReferenceAcceleration()
    previous_torque = None
    squared, worst, variation = np.zeros(runs), np.zeros(runs), np.zeros(runs)
    for k in range(samples):
        t = build.sample_time(k, path_values['period'])
        new_counts = (np.rint(q1 / quantum), np.rint(q2 / quantum))  # Encoder.counts, arrays
        reading = ((encoder.angle(new_counts[0]), encoder.angle(new_counts[1])),
                   (backward_difference_velocity(new_counts[0], counts[0], quantum, period),
                    backward_difference_velocity(new_counts[1], counts[1], quantum, period)))
        counts = new_counts
        (m1, m2), qd = delay.push(reading)
        setpoint = line.sample(t)
        trig = _trig(m1, m2)
        track = tracking_state_from_trig(arm, trig, qd, setpoint.position, setpoint.velocity)
        sigma = sliding_surface(axis['sliding_slope'], track.error, track.error_rate)
        if law == 'chattering_free_smc':
            before = sigma if previous_sigma is None else previous_sigma
            raw = chattering_free_force(force, sigma, before, mn, axis['update_gain'],
                                        axis['lyapunov_rate'], 1.0 / period)
        else:
            acc = reference_acceleration(setpoint.velocity, period)
            if law == 'sign_smc':
                switch = (np.sign(sigma[0]), np.sign(sigma[1]))
            else:
                phi = axis['boundary_layer']
                switch = (np.clip(sigma[0] / phi[0], -1, 1), np.clip(sigma[1] / phi[1], -1, 1))
            raw = sliding_mode_force(mn, acc, axis['sliding_slope'], track.error_rate,
                                     axis['switching_gain'], switch)
        limit = axis['force_limit']
        force = (np.clip(raw[0], -limit[0], limit[0]), np.clip(raw[1], -limit[1], limit[1]))
        previous_sigma = sigma
        torque = joint_torque(track.jacobian, force)
        tip = forward_kinematics_from_trig(plant.arm, *_trig(q1, q2))
        error = np.hypot(setpoint.position[0] - tip[0], setpoint.position[1] - tip[1])
        squared += error * error
        np.maximum(worst, error, out=worst)
        if previous_torque is not None:
            variation += (np.abs(torque[0] - previous_torque[0])
                          + np.abs(torque[1] - previous_torque[1]))
        previous_torque = torque
        if k + 1 < samples:
            q1, q2, v1, v2, _, _ = dynamics.step_arrays(
                disturbance.acting_on(plant, t), q1, q2, v1, v2, torque[0], torque[1], period)
        if progress is not None:
            progress(k + 1, samples)
    duration = (samples - 1) * path_values['period']
    return SweepResult({name: np.array(value) for name, value in g.items()},
                       np.sqrt(squared / samples), worst, variation / duration)


def pareto_front(costs: np.ndarray) -> np.ndarray:
    """Boolean mask of the non-dominated rows of ``costs`` (n, m), every column minimised.

    A row is dominated when another is no worse in every column and better in one.
    """
    costs = np.asarray(costs, float)
    keep = np.ones(len(costs), bool)
    for i, row in enumerate(costs):
        if keep[i]:
            dominated = np.all(costs >= row, axis=1) & np.any(costs > row, axis=1)
            keep &= ~dominated
    return keep
