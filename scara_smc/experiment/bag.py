"""Built-in rosbag2 recorder: rclpy raw subscriptions written as they arrive by ``rosbags``.

The bag is rosbag2 version 9 (what Jazzy's rosbag2 writes) with MCAP storage: message
definitions are embedded, metadata.yaml is written on close, and ``ros2 bag info/play``,
Foxglove and PlotJuggler open it. The CDR bytes are written exactly as published (no
re-serialisation); the type name and RIHS01 hash are taken from the publishers in the graph
and the offered QoS is recorded with each topic. Bag timestamps are receive times on the
recorder's clock: simulated time in lock-step (as ``ros2 bag record --use-sim-time``), system
time in real time.
"""
from __future__ import annotations

import os
import struct
import threading
import time
from pathlib import Path
from typing import Callable, Literal

import yaml
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, ReliabilityPolicy
from rosbags.interfaces import (
    Connection,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from scara_smc.nodes.streams import Stream
from scara_smc.records.files import write_text_atomically

BAG_VERSION: Literal[9] = 9  # rosbag2 0.26 (Jazzy)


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

    Messages that arrive before open_topics() has registered every topic (the publishers
    are not all known yet) are kept and written once it has, so nothing is lost. A
    registration cut short (an interrupt) is completed by the next open_topics() or close().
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
        self._connections: dict[str, Connection] = {}
        self._early: list[tuple[str, bytes, int]] = []
        self._lock = threading.RLock()  # close() registers topics if nothing else did
        self.counts: dict[str, int] = {s.topic: 0 for s in streams}
        self.last_message_time = time.monotonic()  # of the newest message written, s
        self._closed = False

    def open_topics(self, resolved_names: dict[str, str]) -> None:
        """Register every stream with its publishers' type, hash and QoS."""
        with self._lock:
            for stream in self._streams:
                if stream.topic in self._connections:
                    continue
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
            if not self._registered():
                self._early.append((topic, bytes(data), stamp_ns))
                return
            try:
                self._write(topic, data, stamp_ns)
            except OSError as error:
                self.failure = error

    def _registered(self) -> bool:
        return len(self._connections) == len(self._streams)

    def _write(self, topic: str, data: bytes, stamp_ns: int) -> None:
        self._writer.write(self._connections[topic], stamp_ns, data)
        self.counts[topic] += 1
        self.last_message_time = time.monotonic()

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
            if not self._registered():
                self.open_topics({s.topic: self._node.resolve_topic_name(s.topic)
                                  for s in self._streams})
            try:
                self._writer.close()
                set_ros_distro(self.path)
            except OSError as error:
                self.failure = error


def update_metadata(bag: Path, change: Callable[[dict], None]) -> None:
    """Rewrite a closed bag's metadata.yaml after ``change`` edited its
    rosbag2_bagfile_information (in place), whole or not at all."""
    path = Path(bag) / 'metadata.yaml'
    metadata = yaml.safe_load(path.read_text())
    change(metadata['rosbag2_bagfile_information'])
    write_text_atomically(path, yaml.safe_dump(metadata, sort_keys=False))


def set_ros_distro(bag: Path) -> None:
    """metadata.yaml names the ROS distribution (rosbags writes its own name there), as
    rosbag2 does: $ROS_DISTRO, or jazzy, the distribution this package is for. The copy of
    the metadata inside the MCAP file keeps what rosbags wrote."""
    update_metadata(bag, lambda info: info.update(
        ros_distro=os.environ.get('ROS_DISTRO', ROS_DISTRO)))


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


def missing_messages(published: dict[str, int], recorded: dict[str, int]) -> dict[str, int]:
    """Per topic, how many of the messages the nodes say they ``published`` (on
    /diagnostics) are not among those ``recorded``: a count that arrived late understates a
    loss, never invents one."""
    return {topic: count - recorded.get(topic, 0) for topic, count in published.items()
            if count > recorded.get(topic, 0)}

