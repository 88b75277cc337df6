"""Read an experiment bag (recorded here or by ``ros2 bag record``) into arrays, and compute
its metrics with the same functions as the simulator. ROS-free: the bag is read by
``rosbags`` with the message definitions stored in the bag itself."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeGuard

import numpy as np

from scara_smc.core import metrics
from scara_smc.core.arithmetic import ARRAY
from scara_smc.core.arm import forward_kinematics, jacobian, solve2, transpose2
from scara_smc.names import (
    CONTROLLER_LOOP,
    DIAGNOSTICS,
    FORCE,
    JOINT_COMMANDS,
    JOINT_STATES,
    PLANT_LOOP,
    SETPOINT_POSE,
    SETPOINT_TWIST,
    TRUE_JOINT_STATES,
)
from scara_smc.params import build, definitions, parameters
from scara_smc.params.node_parameters import (
    ControllerNodeParameters,
    PlantNodeParameters,
    TrajectoryNodeParameters,
)
from scara_smc.records.bag_reading import (
    TOPIC_TYPES,
    BagError,
    collector_paused,
    read_bag,
    topic_is,
)


@dataclass
class ExperimentRecord:
    """One row per sample (the joint states' stamps); arrays of shape (n,) or (n, 2).

    t: sample time relative to the first joint state, s. q_measured, qd_measured, effort:
    the plant's joint_states. q_true: plant/true_joint_states (None if not recorded).
    x_desired, v_desired: setpoints at the state's stamp. torque: the controller's command.
    force, sliding, measured_error: the controller's diagnostic topics (None if absent).
    """

    t: np.ndarray
    q_measured: np.ndarray
    qd_measured: np.ndarray
    effort: np.ndarray
    q_true: np.ndarray | None
    x_desired: np.ndarray
    v_desired: np.ndarray
    torque: np.ndarray
    force: np.ndarray | None
    sliding: np.ndarray | None
    measured_error: np.ndarray | None
    counts: dict[str, int] = field(default_factory=dict)
    parameters: dict[str, dict[str, Any]] | None = None
    # what makes the run less than a complete, clean run (foreign or duplicate messages,
    # missing samples, safe-torque-off or missed periods, intruders); empty when clean
    problems: list[str] = field(default_factory=list)
    # the last loop statuses of the plant and the controller on /diagnostics ({} if none)
    plant_loop: dict[str, str] = field(default_factory=dict)
    controller_loop: dict[str, str] = field(default_factory=dict)


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _xy(v) -> tuple[float, float]:
    return (v.x, v.y)


def _ordered(msg, field_name: str, joint_names: list[str]) -> list[float]:
    values = list(getattr(msg, field_name))
    return [values[msg.name.index(j)] for j in joint_names]


def _topic(topics: dict[str, list], name: str) -> str | None:
    """The bag's topic ``name`` under any namespace (``/ns/joint_states``), None if absent."""
    return next((topic for topic in topics if topic_is(topic, name)), None)


def _find(topics: dict[str, list], name: str) -> list | None:
    """Messages of topic ``name`` under any namespace (``/ns/joint_states``)."""
    topic = _topic(topics, name)
    return None if topic is None else topics[topic]


def at_stamps(msgs: list | None, extract, stamps: list[int]) -> np.ndarray:
    """Setpoint vectors at the joint states' stamps, shape (n, 2).

    Lock-step stamps coincide and are taken as they are. In real time the setpoints lie on
    their own 1 ms grid (from the first state's stamp) and the states on the wall clock:
    each state gets the setpoint interpolated linearly to its stamp, as the controller does
    (NaN outside the published setpoints).
    """
    out = np.full((len(stamps), 2), np.nan)
    if not msgs:
        return out
    by_stamp = {_stamp(m): extract(m) for m in msgs}
    if all(s in by_stamp for s in stamps):
        return np.array([by_stamp[s] for s in stamps], dtype=float)
    grid = np.array(sorted(by_stamp), dtype=np.int64)
    values = np.array([by_stamp[g] for g in grid], dtype=float)
    query = np.array(stamps, dtype=np.int64)
    inside = (query >= grid[0]) & (query <= grid[-1])
    for axis in range(2):
        out[inside, axis] = np.interp(query[inside] - grid[0], grid - grid[0], values[:, axis])
    return out


def _usable(msg, joint_names: list[str], *fields: str) -> bool:
    names = list(msg.name)
    return all(names.count(j) == 1 for j in joint_names) and all(
        len(getattr(msg, f)) == len(names) for f in fields)


def _namespace(topics: dict[str, list], name: str) -> str:
    """The namespace of the graph whose topic ``name`` the bag holds ('arm1/' for
    /arm1/joint_states, '' at the root)."""
    topic = _topic(topics, name) or '/' + name
    return topic.strip('/')[:-len(name)]


def _last_status(diagnostics: list | None, name: str, namespace: str = '') -> dict[str, str]:
    """Key-values of the last status ``name`` in the bag, with its message as _message, of
    the graph in ``namespace`` ('arm1/': 'arm1/plant: loop', names.status_name): other
    graphs of the domain write on /diagnostics too."""
    name = namespace + name
    for array in reversed(diagnostics or []):
        for status in array.status:
            if status.name == name:
                return {kv.key: kv.value for kv in status.values} | {'_message': status.message}
    return {}


@collector_paused()
def read_record(bag: Path) -> ExperimentRecord:
    """The experiment's time series from a bag; the joint states define the samples.

    Joint states that do not name the joints, or repeat a stamp already seen, are left out
    and counted in ``problems``, as are samples missing against the run's parameters and
    what the plant reported (safe torque off, missed periods, intruders)."""
    contents = read_bag(bag)
    topics, run_parameters = contents.topics, contents.parameters
    states = _find(topics, JOINT_STATES)
    if not states:
        raise BagError(f'{bag}: no joint states ({TOPIC_TYPES[JOINT_STATES]} on '
                       f'{JOINT_STATES})')
    plant_values = (run_parameters or {}).get('plant', {})
    joint_names = list(plant_values.get('joint_names') or states[0].name)
    if len(joint_names) != 2 or len(set(joint_names)) != 2:
        raise BagError(f'{bag}: the joint states name the joints [{", ".join(joint_names)}]'
                       " (the first's names, without the run's joint_names): not the arm's two")
    problems = list(contents.problems)
    usable = [m for m in states if _usable(m, joint_names, 'position', 'velocity', 'effort')]
    if len(usable) < len(states):
        problems.append(f'{len(states) - len(usable)} joint state(s) without the joints '
                        f"{', '.join(joint_names)} (not from this plant), left out")
    seen, states = set(), []
    for m in usable:
        if _stamp(m) not in seen:
            seen.add(_stamp(m))
            states.append(m)
    if len(states) < len(usable):
        problems.append(f'{len(usable) - len(states)} joint state(s) repeat a stamp (two '
                        'publishers on one domain?), left out')
    if not states:
        raise BagError(f'{bag}: no joint state names the joints {", ".join(joint_names)}')
    stamps = [_stamp(m) for m in states]
    index = {s: i for i, s in enumerate(stamps)}
    n = len(states)

    def by_stamp(msgs, extract) -> np.ndarray:
        out = np.full((n, 2), np.nan)
        for m in msgs:
            i = index.get(_stamp(m))
            if i is not None:
                out[i] = extract(m)
        return out

    def if_any(msgs, extract) -> np.ndarray | None:
        return by_stamp(msgs, extract) if msgs else None

    true = [m for m in _find(topics, TRUE_JOINT_STATES) or []
            if _usable(m, joint_names, 'position')]
    commands = [m for m in _find(topics, JOINT_COMMANDS) or []
                if _usable(m, joint_names, 'effort')]
    if commands:
        torque = by_stamp(commands, lambda m: _ordered(m, 'effort', joint_names))
    else:
        array_commands = _find(topics, 'effort_controller/commands') or []
        torque = np.array([list(m.data)[:2] for m in array_commands][:n]).reshape(-1, 2)
        if len(torque) < n:  # answers arrive in order; pad what never came
            torque = np.vstack([torque, np.full((n - len(torque), 2), np.nan)])
    pose = at_stamps(_find(topics, SETPOINT_POSE), lambda m: _xy(m.pose.position), stamps)
    twist = at_stamps(_find(topics, SETPOINT_TWIST), lambda m: _xy(m.twist.linear), stamps)
    namespace = _namespace(topics, JOINT_STATES)
    plant_loop = _last_status(topics.get(DIAGNOSTICS), PLANT_LOOP, namespace)
    controller_loop = _last_status(topics.get(DIAGNOSTICS), CONTROLLER_LOOP, namespace)
    return ExperimentRecord(
        t=(np.array(stamps) - stamps[0]) * 1e-9,
        q_measured=np.array([_ordered(m, 'position', joint_names) for m in states]),
        qd_measured=np.array([_ordered(m, 'velocity', joint_names) for m in states]),
        effort=np.array([_ordered(m, 'effort', joint_names) for m in states]),
        q_true=if_any(true, lambda m: _ordered(m, 'position', joint_names)),
        x_desired=pose, v_desired=twist, torque=torque,
        force=if_any(_find(topics, FORCE), lambda m: _xy(m.wrench.force)),
        sliding=if_any(_find(topics, 'controller/sliding_surface'), lambda m: _xy(m.vector)),
        measured_error=if_any(_find(topics, 'controller/tracking_error'),
                                lambda m: _xy(m.vector)),
        counts={topic: len(msgs) for topic, msgs in topics.items()},
        parameters=run_parameters,
        problems=problems + _run_problems(run_parameters, len(states), plant_loop,
                                          controller_loop),
        plant_loop=plant_loop, controller_loop=controller_loop)


def _run_problems(run_parameters, samples: int, plant: dict[str, str],
                  controller: dict[str, str]) -> list[str]:
    """Samples missing against the parameters, and what the plant and the controller
    reported at the end (any parameter service client may change the gains)."""
    problems = []
    if run_parameters and run_parameters.get('plant') and run_parameters.get('trajectory'):
        period = PlantNodeParameters.from_values(run_parameters['plant']).period
        expected = build.sample_count(period, build.path(TrajectoryNodeParameters.from_values(
            run_parameters['trajectory']).path).duration) + 1
        if samples != expected:
            problems.append(f'{samples} of the run\'s {expected} samples recorded')
    if plant:
        for key, what in (('torque_off_periods', 'periods of safe torque off'),
                          ('missed_periods', 'missed periods'),
                          ('ignored_commands', 'commands ignored')):
            if int(plant.get(key, 0) or 0):
                problems.append(f'{plant[key]} {what} (plant)')
        if plant.get('intruders'):
            problems.append(f"intruder: {plant['intruders']}")
    if int(controller.get('gain_changes', 0) or 0):
        problems.append(f"the gains were changed {controller['gain_changes']} time(s) during "
                        'the run (parameter service)')
    if controller.get('intruders'):
        problems.append(f"intruder: {controller['intruders']}")
    return problems


def record_parameters(record: ExperimentRecord,
                      files=(), overrides=None) -> dict[str, dict[str, Any]]:
    """The run's parameters: those stored in the bag, node by node; a node whose values the
    bag does not hold (assumed_parameters) takes the given files and the defaults."""
    given = parameters.graph_values(files, overrides)
    stored = record.parameters or {}
    return {node: stored.get(node) or values for node, values in given.items()}


def assumed_parameters(record: ExperimentRecord) -> list[str]:
    """The nodes whose parameters the bag does not hold (record_parameters assumes them)."""
    stored = record.parameters or {}
    return [node for node in definitions.NODE_NAMES if not stored.get(node)]


def _complete(series: np.ndarray | None) -> TypeGuard[np.ndarray]:
    return series is not None and not np.isnan(series).any()


def tip_positions(record: ExperimentRecord, values: dict[str, dict]) -> np.ndarray:
    """Tip positions (m): from the true joint angles if recorded on every sample, else from
    the encoders (evaluation_period_samples.* > 1, or not recorded), within 2 pi / N rad."""
    arm = build.arm_parameters(PlantNodeParameters.from_values(values['plant']).arm)
    q = record.q_true if _complete(record.q_true) else record.q_measured
    return np.column_stack(forward_kinematics(arm, (q[:, 0], q[:, 1]), ARRAY))


def tracking_error_max(record: ExperimentRecord, values: dict[str, dict]) -> float | None:
    """The largest tracking error of the run, m: max_k |x_d(k) - x(q(k))| over every recorded
    sample with a setpoint, x(q) the forward kinematics of the plant's own joint angles
    (tip_positions), whoever commanded them; None when no sample has both."""
    error = np.hypot(*(record.x_desired - tip_positions(record, values)).T)
    error = error[~np.isnan(error)]
    return float(error.max()) if error.size else None


def task_forces(record: ExperimentRecord, values: dict[str, dict]) -> np.ndarray:
    """Task-space forces F (N) per sample: the controller's force topic if recorded on every
    sample, else solved from its torque command and the joint state it answered, with the
    controller's model of the arm: tau = J^T(q) F (eq. 26), so F = J^-T tau exactly."""
    if _complete(record.force):
        return record.force
    arm = build.arm_parameters(ControllerNodeParameters.from_values(values['controller']).arm)
    q, tau = record.q_measured, record.torque
    return np.column_stack(solve2(transpose2(jacobian(arm, (q[:, 0], q[:, 1]), ARRAY)),
                                  (tau[:, 0], tau[:, 1])))


def record_metrics(record: ExperimentRecord, values: dict[str, dict],
                   cutoff: float = metrics.DEFAULT_HIGH_FREQUENCY_CUTOFF) -> metrics.RunMetrics:
    """Metrics of a recorded run, computed like experiment_metrics() of the simulator."""
    cruise = build.cruise_window(TrajectoryNodeParameters.from_values(
        values['trajectory']).path)
    answered = ~np.isnan(record.torque).any(axis=1) & ~np.isnan(record.x_desired).any(axis=1)
    error = record.x_desired - tip_positions(record, values)
    force = task_forces(record, values)
    keep = answered & ~np.isnan(force).any(axis=1)
    if keep.sum() < 2:
        raise ValueError(f'{int(keep.sum())} of {len(keep)} samples have a command and a '
                         'setpoint: no metrics (the controller answered almost nothing)')
    return metrics.run_metrics(record.t[keep], error[keep], force[keep], record.torque[keep],
                               cruise, cutoff,
                               PlantNodeParameters.from_values(values['plant']).torque_limits)
