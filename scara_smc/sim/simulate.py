"""ROS-free closed-loop run of the experiment, built from the same core objects as the nodes.

Timing at sample k (t_k = k T), exactly as the node graph runs in lock-step: the plant's half
of the loop is scara_smc.sim.closed_loop.PlantSide (encoders read at q(t_k), the torque held and
integrated over [t_k, t_k+1)), the plant node's too; in between, the law computes F(k) and
tau(k) from the reading and the setpoint x_d(t_k), x_d'(t_k).

There is no transport delay: the command computed from sample k acts from t_k on, as the DSP
did (its computation took a small fraction of the 1 ms period).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from scara_smc.core import metrics
from scara_smc.core.arm import forward_kinematics
from scara_smc.params import build
from scara_smc.params.node_parameters import PlantNodeParameters
from scara_smc.sim.closed_loop import PlantSide


@dataclass
class SimulationResult:
    """Time series of one run, one row per sample k = 0..N (arrays of shape (N+1,) or (N+1, 2)).

    t: sample times, s. q, qd: true joint angles (rad) and velocities (rad/s).
    q_measured, qd_measured: what the encoders reported. x: true tip position, m.
    x_desired, v_desired: setpoint position (m) and velocity (m/s).
    error: x_desired - x with the true tip, m (evaluation). measured_error: the law's e, m.
    sliding: sigma, m/s. force: F, N. torque: commanded tau, N m. applied_torque: the torque the
    plant held over [t_k, t_k+1) after saturation, N m (zero at the last sample).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_measured: np.ndarray
    qd_measured: np.ndarray
    x: np.ndarray
    x_desired: np.ndarray
    v_desired: np.ndarray
    error: np.ndarray
    measured_error: np.ndarray
    sliding: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    applied_torque: np.ndarray
    parameters: dict[str, dict[str, Any]] = field(default_factory=dict)


def simulate(values: Mapping[str, Mapping[str, Any]]) -> SimulationResult:
    """Run the experiment from resolved parameter values of each node.

    ``values`` maps 'plant', 'trajectory' and 'controller' to their parameter values, as
    scara_smc.params.parameters.graph_values() returns them.
    """
    setup = build.experiment_setup(values['plant'])
    plant_side, count = PlantSide(setup), setup.samples
    law = build.controller(values['controller'])

    names = ('q', 'qd', 'q_measured', 'qd_measured', 'x', 'x_desired', 'v_desired',
             'measured_error', 'sliding', 'force', 'torque', 'applied_torque')
    rows: dict[str, list] = {name: [] for name in names}
    t = [setup.sample_time(k) for k in range(count)]
    for k in range(count):
        state = plant_side.state
        q_measured, qd_measured = plant_side.read()
        setpoint = setup.path.sample(t[k])
        out = law.update(q_measured, qd_measured, setpoint.position, setpoint.velocity)
        for name, value in (('q', state.q), ('qd', state.qd), ('q_measured', q_measured),
                            ('qd_measured', qd_measured),
                            ('x', forward_kinematics(setup.plant.arm, state.q)),
                            ('x_desired', setpoint.position), ('v_desired', setpoint.velocity),
                            ('measured_error', out.error), ('sliding', out.sliding),
                            ('force', out.force), ('torque', out.torque)):
            rows[name].append(value)
        rows['applied_torque'].append(plant_side.advance(out.torque) if k + 1 < count
                                      else (0.0, 0.0))
    arrays = {name: np.array(rows[name], dtype=float).reshape(count, 2) for name in names}
    return SimulationResult(t=np.array(t), error=arrays['x_desired'] - arrays['x'],
                            parameters={n: dict(v) for n, v in values.items()}, **arrays)


def experiment_metrics(result: SimulationResult,
                       cutoff: float = metrics.DEFAULT_HIGH_FREQUENCY_CUTOFF) -> metrics.RunMetrics:
    """Metrics of a run: true-tip tracking error, commanded force and torque."""
    cruise = build.cruise_window(result.parameters['trajectory'])
    return metrics.run_metrics(result.t, result.error, result.force, result.torque, cruise,
                               cutoff, PlantNodeParameters.from_values(
                                   result.parameters['plant']).torque_limits)
