"""Built-in rosbag2 recorder: rclpy raw subscriptions written as they arrive by ``rosbags``.

The bag is rosbag2 version 9 (what Jazzy's rosbag2 writes) with MCAP storage: message
definitions are embedded, metadata.yaml is written on close, and ``ros2 bag info/play``,
Foxglove and PlotJuggler open it. The CDR bytes are written exactly as published (no
re-serialisation); the type name and RIHS01 hash are taken from the publishers in the graph
and the offered QoS is recorded with each topic. Bag timestamps are receive times on the
recorder's clock: simulated time in lock-step (as ``ros2 bag record --use-sim-time``), system
time in real time.

Executable: ``recorder -o BAG`` records the experiment's topics until Ctrl-C (the experiment
tool runs the same recorder inside its own process). Its node is /scara_smc_recorder: nodes
started with ``-p required_subscriber:=/scara_smc_recorder`` wait for it before their first
sample (and, in lock-step, whenever it falls behind), so the bag starts at sample 0.
"""
from __future__ import annotations

import argparse
import os
import signal
import struct
import sys
import threading
from pathlib import Path

import rclpy
import yaml
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.typesys import Stores, get_typestore

from scara_smc.names import JOINT_STATES, PARAMETERS_KEY
from scara_smc.nodes.observer import Stream
from scara_smc.tools.cli import new_folder

BAG_VERSION = 9  # rosbag2 0.26 (Jazzy)
ROS_DISTRO = 'jazzy'  # the distribution the package is built for


def _duration(d) -> QosTime:
    ns = d.nanoseconds
    # rclpy reports "infinite" as a huge value; rosbag2 writes it as its max (2^63 - 1 ns)
    if ns >= 2 ** 63 - 1 or ns < 0:
        return QosTime(sec=2147483647, nsec=4294967295)
    return QosTime(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def bag_qos(profile) -> Qos:
    """rosbags Qos record of an rclpy QoSProfile (as offered by a publisher)."""
    history = {HistoryPolicy.KEEP_LAST: QosHistory.KEEP_LAST,
               HistoryPolicy.KEEP_ALL: QosHistory.KEEP_ALL}.get(profile.history,
                                                                 QosHistory.UNKNOWN)
    reliability = {ReliabilityPolicy.RELIABLE: QosReliability.RELIABLE,
                   ReliabilityPolicy.BEST_EFFORT: QosReliability.BEST_EFFORT}.get(
        profile.reliability, QosReliability.UNKNOWN)
    durability = {DurabilityPolicy.VOLATILE: QosDurability.VOLATILE,
                  DurabilityPolicy.TRANSIENT_LOCAL: QosDurability.TRANSIENT_LOCAL}.get(
        profile.durability, QosDurability.UNKNOWN)
    liveliness = {LivelinessPolicy.AUTOMATIC: QosLiveliness.AUTOMATIC,
                  LivelinessPolicy.MANUAL_BY_TOPIC: QosLiveliness.MANUAL_BY_TOPIC}.get(
        profile.liveliness, QosLiveliness.UNKNOWN)
    return Qos(history=history, depth=profile.depth, reliability=reliability,
               durability=durability, deadline=_duration(profile.deadline),
               lifespan=_duration(profile.lifespan), liveliness=liveliness,
               liveliness_lease_duration=_duration(profile.liveliness_lease_duration),
               avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions)


class BagRecorder:
    """Writes the raw messages of ``streams`` into a new bag at ``path``.

    Messages that arrive before open_topics() (the publishers are not all known yet) are
    kept and written once the topics are registered, so nothing is lost.
    """

    def __init__(self, path: Path, node: Node, streams: list[Stream],
                 custom_data: dict[str, str] | None = None) -> None:
        self.path = Path(path)
        self.failure: OSError | None = None  # the error that stopped the recording
        self._node = node
        self._streams = streams
        self._typestore = get_typestore(Stores.ROS2_JAZZY)
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        for key, value in (custom_data or {}).items():
            self._writer.set_custom_data(key, value)
        self._writer.open()
        self._connections: dict[str, object] = {}
        self._early: list[tuple[str, bytes, int]] = []
        self._lock = threading.RLock()  # close() registers topics if nothing else did
        self.counts: dict[str, int] = {s.topic: 0 for s in streams}
        self._closed = False

    def open_topics(self, resolved_names: dict[str, str]) -> None:
        """Register every stream with its publishers' type, hash and QoS."""
        with self._lock:
            for stream in self._streams:
                name = resolved_names[stream.topic]
                infos = self._node.get_publishers_info_by_topic(name)
                msgtype = infos[0].topic_type if infos else _type_name(stream.type)
                rihs01 = str(infos[0].topic_type_hash) if infos else None
                msgdef, _ = self._typestore.generate_msgdef(msgtype, ros_version=2)
                if rihs01 is None or not rihs01.startswith('RIHS01_'):
                    rihs01 = self._typestore.hash_rihs01(msgtype)
                self._connections[stream.topic] = self._writer.add_connection(
                    name, msgtype, msgdef=msgdef, rihs01=rihs01,
                    offered_qos_profiles=[bag_qos(i.qos_profile) for i in infos])
            early, self._early = self._early, []
            for topic, data, stamp in early:
                self._write(topic, data, stamp)

    def write(self, topic: str, data: bytes, stamp_ns: int) -> None:
        """Write one message (CDR bytes) received at ``stamp_ns``.

        A write that fails (disk full, file too large) stops the recording: ``failure``
        holds the error and nothing more is written, so that the chunks already on disk stay
        readable (bag_recover)."""
        with self._lock:
            if self._closed or self.failure is not None:
                return
            if not self._connections:
                self._early.append((topic, bytes(data), stamp_ns))
                return
            try:
                self._write(topic, data, stamp_ns)
            except OSError as error:
                self.failure = error

    def _write(self, topic: str, data: bytes, stamp_ns: int) -> None:
        self._writer.write(self._connections[topic], stamp_ns, data)
        self.counts[topic] += 1

    def set_custom_data(self, key: str, value: str) -> None:
        """An entry of the bag's custom_data (metadata.yaml), written when it closes."""
        with self._lock:
            self._writer.set_custom_data(key, value)

    def close(self) -> None:
        """Write the summary and metadata.yaml; the bag is complete after this."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            if self.failure is not None:  # the file ends with the last complete chunk
                return
            if not self._connections:
                self.open_topics({s.topic: s.topic for s in self._streams})
            try:
                self._writer.close()
                set_ros_distro(self.path)
            except OSError as error:
                self.failure = error


def set_ros_distro(bag: Path) -> None:
    """metadata.yaml names the ROS distribution (rosbags writes its own name there), as
    rosbag2 does: $ROS_DISTRO, or jazzy, the distribution this package is for. The copy of
    the metadata inside the MCAP file keeps what rosbags wrote."""
    path = Path(bag) / 'metadata.yaml'
    metadata = yaml.safe_load(path.read_text())
    metadata['rosbag2_bagfile_information']['ros_distro'] = os.environ.get(
        'ROS_DISTRO', ROS_DISTRO)
    path.write_text(yaml.safe_dump(metadata, sort_keys=False))


# MCAP bytes around each message: its record header (opcode, length, channel, sequence,
# log and publish time: 31) and its entry in the chunk's message index (16)
MCAP_BYTES_PER_MESSAGE = 47


def estimated_bag_bytes(streams: list[Stream], samples: int, joints: int) -> int:
    """Size of a bag of ``samples`` samples of the per-period ``streams``, bytes: each
    stream's serialised message (JointState with ``joints`` joints) and MCAP's own bytes."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    total = 0
    for stream in streams:
        if not stream.per_period:
            continue
        msg = stream.type()
        if isinstance(msg, JointState):
            msg.name = ['joint_name_x'] * joints
            msg.position = msg.velocity = msg.effort = [0.0] * joints
        elif hasattr(msg, 'data'):
            msg.data = [0.0] * joints
        size = len(serialize_message(msg)) + MCAP_BYTES_PER_MESSAGE
        total += size * stream.expected(samples)
    return total


def header_stamp_ns(cdr: bytes) -> int:
    """The header stamp of a serialised message that starts with a std_msgs/Header, ns."""
    little_endian = cdr[1] & 1  # CDR encapsulation: 0x0001 little, 0x0000 big endian
    sec, nanosec = struct.unpack_from('<iI' if little_endian else '>iI', cdr, 4)
    return sec * 1_000_000_000 + nanosec


def _type_name(msg_type: type) -> str:
    module = msg_type.__module__.split('.')
    return f'{module[0]}/msg/{msg_type.__name__}'


RECORDER_NODE = 'scara_smc_recorder'


def main(argv: list[str] | None = None) -> int:
    """Record the experiment's topics to an MCAP bag until Ctrl-C (SIGINT) or SIGTERM.

    For a bag from sample 0, start the nodes with -p
    required_subscriber:=/scara_smc_recorder: they wait for this recorder. Without it, nodes
    that start by themselves (autostart) may run before the recorder is connected, and the
    bag then starts later (the recorder says so when it stops)."""
    # SIGINT and SIGTERM end the loop below (not inside rclpy), so the bag is closed in
    # order; from the first step on (a signal during start-up stops it once it is built)
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    from scara_smc.nodes.observer import ExperimentObserver, ObserverRunner, recorded_streams
    from scara_smc.nodes.runtime import (
        command_line_values,
        refusal_message,
        schedule_worker_threads,
    )
    from scara_smc.tools.ros_env import use_discovery_profile, use_localhost_ros
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = argv[argv.index('--ros-args'):] if '--ros-args' in argv else []
    argv = argv[:len(argv) - len(ros_args)]
    parser = argparse.ArgumentParser(prog='recorder', description=' '.join(main.__doc__.split()))
    parser.add_argument('-o', '--output', required=True, type=new_folder,
                        help='bag folder to create (it must not exist)')
    parser.add_argument('--time-mode', choices=['lock_step', 'real_time'], default='lock_step')
    parser.add_argument('--command-interface', choices=['joint_state', 'float64_multi_array'],
                        default='joint_state')
    args = parser.parse_args(argv)
    use_localhost_ros()
    use_discovery_profile()
    rclpy.init(args=['recorder', *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    lock_step = args.time_mode == 'lock_step'
    first_stamp_ns: list[int] = []
    streams = recorded_streams(args.command_interface, args.time_mode == 'lock_step')
    recorder: BagRecorder | None = None

    def on_message(topic, data):
        if not first_stamp_ns and topic == JOINT_STATES:
            first_stamp_ns.append(header_stamp_ns(data))
        recorder.write(topic, data, observer.receive_time_ns())

    observer = ExperimentObserver(streams, raw=True, on_message=on_message,
                                  name=RECORDER_NODE, use_sim_time=lock_step)
    try:
        recorder = BagRecorder(args.output, observer, streams)
    except (OSError, WriterError) as error:  # checked above; this is what the disk said
        print(f'recorder: cannot create {args.output}: '
              f'{getattr(error, "strerror", None) or error}', file=sys.stderr, flush=True)
        observer.destroy_node()
        rclpy.try_shutdown()
        return 2
    runner = ObserverRunner([observer])
    # the recording threads below the loop in real time (the recorder section; the files and
    # -p values of --ros-args apply), as inside experiment
    values = {**command_line_values('recorder', ['recorder', *ros_args]),
              'time_mode': args.time_mode}
    scheduling = schedule_worker_threads('recorder', values)
    if scheduling.refused:
        print(f'recorder: warning: {refusal_message(scheduling)}', file=sys.stderr, flush=True)
    graph_parameters: dict[str, dict] = {}
    try:
        while not stop.is_set() and observer.missing_connections(include_start=False):
            stop.wait(0.05)
        recorder.open_topics({s.topic: observer.resolved_topic(s.topic) for s in streams})
        print(f'recorder: recording {len(streams)} topics to {args.output}', flush=True)
        read_graph_parameters(observer, graph_parameters, PARAMETER_TIMEOUT)
        stop.wait()
    finally:
        unread = read_graph_parameters(observer, graph_parameters,
                                       PARAMETER_TIMEOUT / 4)  # those not read at the start
        for kind, problem in unread.items():
            print(f'recorder: warning: the parameters of {kind} are not in the bag ({problem}); '
                  'report assumes the package defaults for it', file=sys.stderr, flush=True)
        recorder.set_custom_data(PARAMETERS_KEY, yaml.safe_dump(graph_parameters,
                                                                sort_keys=True))
        runner.stop()
        recorder.close()
        print(f'recorder: {sum(recorder.counts.values())} messages in {args.output}', flush=True)
        for line in losses(observer.published_counts(), recorder.counts):
            print(f'recorder: warning: {line}', file=sys.stderr, flush=True)
        if lock_step and first_stamp_ns and first_stamp_ns[0] > 0:
            print(f'recorder: warning: the bag starts at t = {first_stamp_ns[0] * 1e-9:.3f} s: '
                  'the plant started before this recorder was connected; for a bag from '
                  f'sample 0 start the nodes with -p required_subscriber:=/{RECORDER_NODE}',
                  file=sys.stderr, flush=True)
        observer.destroy_node()
        rclpy.try_shutdown()
    return 0


PARAMETER_TIMEOUT = 4.0  # s to wait for a node's parameter service


def read_graph_parameters(observer: Node, into: dict[str, dict],
                          timeout: float) -> dict[str, str]:
    """Each graph node's parameters not in ``into`` yet (its own, as
    parameter_definitions.yaml declares them) through its parameter service, into ``into``
    by node kind, as experiment stores the run's in the bag; the nodes that did not answer,
    with why."""
    from scara_smc.nodes.graph import graph_node_name
    from scara_smc.nodes.observer import GraphTimeout, node_parameters
    from scara_smc.parameters import NODE_NAMES, definitions_for
    unread = {}
    for kind in NODE_NAMES:
        if kind in into:
            continue
        name = graph_node_name(observer, kind)
        try:
            into[kind] = node_parameters(observer, name, list(definitions_for(kind)), timeout)
        except GraphTimeout as error:
            unread[kind] = str(error)
    return unread


def missing_messages(published: dict[str, int], recorded: dict[str, int]) -> dict[str, int]:
    """Per topic, how many of the messages the nodes say they ``published`` (on
    /diagnostics) are not among those ``recorded``: a count that arrived late understates a
    loss, never invents one."""
    return {topic: count - recorded.get(topic, 0) for topic, count in published.items()
            if count > recorded.get(topic, 0)}


def losses(published: dict[str, int], recorded: dict[str, int]) -> list[str]:
    """'joint_states: 384 of 2501 messages the nodes published are not in the bag', per
    topic (missing_messages), and what avoids it."""
    lines = [f'{topic}: {missing} of {published[topic]} messages the nodes published are not '
             'in the bag' for topic, missing in sorted(missing_messages(published,
                                                                        recorded).items())]
    if lines:
        lines.append('nodes that started before this recorder was connected send their first '
                     f'messages to no one: start them with -p required_subscriber:=/'
                     f'{RECORDER_NODE} for a complete bag')
    return lines


if __name__ == '__main__':
    raise SystemExit(main())
