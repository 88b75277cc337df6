"""ROS-free closed-loop run of the experiment, built from the same core objects as the nodes:
sim.closed_loop.ClosedLoop stepped to the end, each sample recorded (SimulationResult).

Timing at sample k (t_k = k T) is the node graph's in lock-step (sim.closed_loop): encoders
read at q(t_k), F(k) and tau(k) from that reading and x_d(t_k), x_d'(t_k), the torque held
and integrated over [t_k, t_k+1).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from scara_smc.core import metrics
from scara_smc.core.arm import forward_kinematics
from scara_smc.params import build
from scara_smc.params.node_parameters import (
    ControllerNodeParameters,
    PlantNodeParameters,
    TrajectoryNodeParameters,
)
from scara_smc.sim.closed_loop import ClosedLoop, LoopSample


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
    plant = PlantNodeParameters.from_values(values['plant'])
    controller = ControllerNodeParameters.from_values(values['controller'])
    gains = build.law_gains(values['controller'], controller.control_law)
    loop = ClosedLoop(build.experiment_setup(plant), build.control_law(controller, gains),
                      controller.control_law)
    recorded = _Recorder(loop.setup.plant.arm)
    loop.run(recorded)
    return recorded.result({n: dict(v) for n, v in values.items()})


class _Recorder:
    """An observer of the loop that keeps every sample's vectors (SimulationResult)."""

    NAMES = ('q', 'qd', 'q_measured', 'qd_measured', 'x', 'x_desired', 'v_desired',
             'measured_error', 'sliding', 'force', 'torque', 'applied_torque')

    def __init__(self, arm) -> None:
        self.arm = arm
        self.t: list[float] = []
        self.rows: dict[str, list] = {name: [] for name in self.NAMES}

    def __call__(self, sample: LoopSample) -> None:
        out, (q_measured, qd_measured) = sample.output, sample.measured
        self.t.append(sample.t)
        for name, value in (('q', sample.state.q), ('qd', sample.state.qd),
                            ('q_measured', q_measured), ('qd_measured', qd_measured),
                            ('x', forward_kinematics(self.arm, sample.state.q)),
                            ('x_desired', sample.setpoint.position),
                            ('v_desired', sample.setpoint.velocity),
                            ('measured_error', out.error), ('sliding', out.sliding),
                            ('force', out.force), ('torque', out.torque),
                            ('applied_torque', sample.applied)):
            self.rows[name].append(value)

    def result(self, parameters: dict[str, dict[str, Any]]) -> SimulationResult:
        count = len(self.t)
        arrays = {name: np.array(rows, dtype=float).reshape(count, 2)
                  for name, rows in self.rows.items()}
        return SimulationResult(t=np.array(self.t), error=arrays['x_desired'] - arrays['x'],
                                parameters=parameters, **arrays)


def experiment_metrics(result: SimulationResult,
                       cutoff: float = metrics.DEFAULT_HIGH_FREQUENCY_CUTOFF) -> metrics.RunMetrics:
    """Metrics of a run: true-tip tracking error, commanded force and torque."""
    cruise = build.cruise_window(TrajectoryNodeParameters.from_values(
        result.parameters['trajectory']).path)
    return metrics.run_metrics(result.t, result.error, result.force, result.torque, cruise,
                               cutoff, PlantNodeParameters.from_values(
                                   result.parameters['plant']).torque_limits)
