"""Reading a rosbag2 bag of the experiment (MCAP or sqlite3, through rosbags) within stated
bounds: its metadata checked before anything else is read, the run's stored parameters, and
every message by topic."""
from __future__ import annotations

import contextlib
import gc
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.typesys import Stores, get_typestore

from scara_smc.names import (
    DIAGNOSTICS,
    EFFORT_CONTROLLER_COMMANDS,
    FORCE,
    JOINT_COMMANDS,
    JOINT_STATES,
    PARAMETERS_KEY,
    SETPOINT_POSE,
    SETPOINT_TWIST,
    SLIDING_SURFACE,
    TRACKING_ERROR,
    TRUE_JOINT_STATES,
)
from scara_smc.params import definitions, errors, parameter_files, parameters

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
def topic_is(topic: str, name: str) -> bool:
    """Whether ``topic`` is ``name`` under some namespace ('/arm1/joint_states')."""
    return topic.rstrip('/').endswith('/' + name) or topic == name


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
                                 if topic_is(connection.topic, name)), connection.msgtype)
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
