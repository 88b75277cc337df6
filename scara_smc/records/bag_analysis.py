"""Read an experiment bag (recorded here or by ``ros2 bag record``) into arrays, and compute
its metrics with the same functions as the simulator. ROS-free: the bag is read by
``rosbags`` with the message definitions stored in the bag itself."""
from __future__ import annotations

import contextlib
import gc
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeGuard

import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.typesys import Stores, get_typestore

from scara_smc.core import metrics
from scara_smc.core.arithmetic import ARRAY
from scara_smc.core.arm import forward_kinematics, jacobian, solve2, transpose2
from scara_smc.names import (
    CONTROLLER_LOOP,
    DIAGNOSTICS,
    EFFORT_CONTROLLER_COMMANDS,
    FORCE,
    JOINT_COMMANDS,
    JOINT_STATES,
    PARAMETERS_KEY,
    PLANT_LOOP,
    SETPOINT_POSE,
    SETPOINT_TWIST,
    SLIDING_SURFACE,
    TRACKING_ERROR,
    TRUE_JOINT_STATES,
)
from scara_smc.params import build, definitions, errors, parameter_files, parameters
from scara_smc.params.node_parameters import (
    ControllerNodeParameters,
    PlantNodeParameters,
    TrajectoryNodeParameters,
)

# the message type of each topic the report reads (under any namespace)
TOPIC_TYPES = {
    JOINT_STATES: 'sensor_msgs/msg/JointState',
    TRUE_JOINT_STATES: 'sensor_msgs/msg/JointState',
    JOINT_COMMANDS: 'sensor_msgs/msg/JointState',
    EFFORT_CONTROLLER_COMMANDS: 'std_msgs/msg/Float64MultiArray',
    SETPOINT_POSE: 'geometry_msgs/msg/PoseStamped',
    SETPOINT_TWIST: 'geometry_msgs/msg/TwistStamped',
    FORCE: 'geometry_msgs/msg/WrenchStamped',
    SLIDING_SURFACE: 'geometry_msgs/msg/Vector3Stamped',
    TRACKING_ERROR: 'geometry_msgs/msg/Vector3Stamped',
    DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
}
# rosbag2 metadata versions the reader (rosbags) knows: 1 (the first) to 9 (Jazzy)
BAG_VERSIONS = range(1, 10)
# a metadata.yaml is a few kB (the run's parameters included); a larger one is no bag's
MAX_METADATA_BYTES = parameter_files.MAX_PARAMETER_FILE_BYTES


class BagError(ValueError):
    """A bag that cannot be read, or holds no experiment: the message says why, in one
    line, naming the bag."""


@dataclass
class BagContents:
    """The messages of a bag by topic (deserialised), the run's parameters if it holds
    them, and what was left out of it (``problems``)."""

    topics: dict[str, list]
    parameters: dict[str, dict[str, Any]] | None
    problems: list[str]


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


def checked_metadata(bag: Path) -> dict[str, Any]:
    """The rosbag2_bagfile_information of ``bag``'s metadata.yaml, checked before the reader
    opens it: a regular file of bounded size, YAML without aliases (parameter_files.load_yaml),
    a version the reader knows, and storage files that are regular, non-empty files of the
    bag folder. BagError naming what is wrong."""
    path = bag / 'metadata.yaml'
    try:
        if not path.is_file():
            raise BagError(f'{bag} is not a rosbag2 folder (no metadata.yaml)')
        if path.stat().st_size > MAX_METADATA_BYTES:
            raise BagError(f'{path}: {path.stat().st_size} bytes, more than a bag\'s metadata '
                           f'({MAX_METADATA_BYTES})')
        text = path.read_text(encoding='utf-8')
    except (OSError, UnicodeDecodeError) as error:
        raise BagError(f'{path}: cannot be read: {error}') from None
    try:
        document = parameter_files.load_yaml(text, str(path))
    except errors.ParameterError as error:
        raise BagError(str(error)) from None
    info = (document or {}).get('rosbag2_bagfile_information') if isinstance(
        document, dict) else None
    if not isinstance(info, dict):
        raise BagError(f'{path}: no rosbag2_bagfile_information mapping')
    version = info.get('version')
    if not isinstance(version, int) or version not in BAG_VERSIONS:
        raise BagError(f'{path}: rosbag2 version {errors.shown(version)}, not one of '
                       f'{BAG_VERSIONS.start}-{BAG_VERSIONS.stop - 1}')
    files = info.get('relative_file_paths')
    if not isinstance(files, list) or not files or not all(isinstance(f, str) for f in files):
        raise BagError(f'{path}: relative_file_paths names no storage file')
    for name in files:  # the reader opens each by its file name, in the bag folder
        try:
            target = (bag / Path(name).name).resolve(strict=True)
        except (OSError, RuntimeError) as error:  # missing, or a symlink loop
            raise BagError(f'{bag}: storage file {errors.shown(name)} cannot be opened: '
                           f'{error}') from None
        if not target.is_file() or target.stat().st_size == 0:
            raise BagError(f'{bag}: storage file {errors.shown(name)} is '
                           + ('empty' if target.is_file() else 'not a regular file'))
    return info


def _run_parameters(info: dict[str, Any], problems: list[str]) -> dict[str, dict] | None:
    """The run's parameters stored in the bag's custom data (experiment, recorder), node by
    node; a node whose stored values its definitions refuse is left out (the report then
    assumes the given or default values for it) and named in ``problems``."""
    custom = info.get('custom_data')
    if not isinstance(custom, dict) or not isinstance(custom.get(PARAMETERS_KEY), str):
        return None
    try:
        stored = parameter_files.load_yaml(custom[PARAMETERS_KEY], PARAMETERS_KEY)
    except errors.ParameterError as error:
        problems.append(f'the run parameters in the bag are unusable ({error}): not used')
        return None
    if not isinstance(stored, dict):
        problems.append(f'the run parameters in the bag ({PARAMETERS_KEY}) are not a mapping '
                        'of nodes: not used')
        return None
    usable = {}
    for node, values in stored.items():
        if node not in definitions.NODE_NAMES:
            continue
        try:
            if not isinstance(values, dict):
                raise errors.ParameterError('not a mapping of parameters')
            parameters.check_values(node, values)
        except errors.ParameterError as error:
            problems.append(f'the {node} parameters in the bag are unusable ({error}): not '
                            'used')
            continue
        usable[node] = values
    return usable


@contextlib.contextmanager
def collector_paused():
    """No cyclic garbage collection inside: building objects that all stay alive only makes
    the collector scan them again and again (a 2.5 s bag: 23000 messages, a fifth of the
    read)."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


@collector_paused()  # tens of thousands of small objects, all kept
def read_bag(bag: Path) -> BagContents:
    """All messages of a bag by topic (deserialised), its run parameters if recorded, and
    what was left out: a topic the report reads (TOPIC_TYPES) of another type. BagError for
    a bag that cannot be read."""
    bag = Path(bag)
    info = checked_metadata(bag)
    problems: list[str] = []
    run_parameters = _run_parameters(info, problems)
    topics: dict[str, list] = {}
    try:
        with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            wanted = []
            for connection in reader.connections:
                expected = next((kind for name, kind in TOPIC_TYPES.items()
                                 if _named(connection.topic, name)), connection.msgtype)
                if connection.msgtype == expected:
                    wanted.append(connection)
                    topics.setdefault(connection.topic, [])
                else:
                    problems.append(f'{connection.topic} holds {connection.msgtype}, not '
                                    f'{expected}: left out')
            for connection, _, raw in (reader.messages(connections=wanted) if wanted
                                       else ()):  # (no connections: it would read all)
                topics[connection.topic].append(reader.deserialize(raw, connection.msgtype))
    except (AnyReaderError, OSError) as error:
        raise BagError(f'{bag}: cannot be read: {" ".join(str(error).split())}') from None
    except Exception as error:  # noqa: BLE001 (a message whose bytes are not its type's)
        raise BagError(f'{bag}: a message cannot be read ({type(error).__name__}: '
                       f'{errors.shown(str(error))})') from None
    return BagContents(topics, run_parameters, problems)


def read_messages(bag: Path) -> tuple[dict[str, list], dict[str, Any] | None]:
    """All messages of a bag by topic (deserialised), and the run parameters if recorded."""
    contents = read_bag(bag)
    return contents.topics, contents.parameters


def _named(topic: str, name: str) -> bool:
    """Whether ``topic`` is ``name`` under some namespace ('/arm1/joint_states')."""
    return topic.rstrip('/').endswith('/' + name) or topic == name


def _topic(topics: dict[str, list], name: str) -> str | None:
    """The bag's topic ``name`` under any namespace (``/ns/joint_states``), None if absent."""
    return next((topic for topic in topics if _named(topic, name)), None)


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
