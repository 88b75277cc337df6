"""bag_recover on MCAP files cut where a SIGKILL would leave them (no ROS needed)."""
import shutil
import subprocess

import pytest
from graph_support import BIN, bounded_memory
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from scara_smc.tools import bag_recover

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
JointState = TYPESTORE.types['sensor_msgs/msg/JointState']
Header = TYPESTORE.types['std_msgs/msg/Header']
Time = TYPESTORE.types['builtin_interfaces/msg/Time']


def _state(k: int):
    import numpy as np
    return JointState(header=Header(stamp=Time(sec=k // 1000, nanosec=(k % 1000) * 1_000_000),
                                    frame_id=''),
                      name=['base_joint', 'elbow_joint'], position=np.array([k * 1e-3, 1.0]),
                      velocity=np.zeros(2), effort=np.zeros(2))


def _write_bag(path, messages: int):
    """A complete bag of ``messages`` joint states; returns the byte size of one chunk."""
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection('/joint_states', 'sensor_msgs/msg/JointState',
                                           typestore=TYPESTORE)
        for k in range(messages):
            raw = TYPESTORE.serialize_cdr(_state(k), 'sensor_msgs/msg/JointState')
            writer.write(connection, k * 1_000_000, raw)
    return path / f'{path.name}.mcap'


def _stamps(bag):
    with AnyReader([bag], default_typestore=TYPESTORE) as reader:
        return [reader.deserialize(raw, c.msgtype).header.stamp.sec * 10 ** 9
                + reader.deserialize(raw, c.msgtype).header.stamp.nanosec
                for c, _, raw in reader.messages()]


def _killed_copy(source_file, tmp_path, keep_bytes: int):
    """The bag as a kill leaves it: no metadata.yaml, the file cut after ``keep_bytes``."""
    killed = tmp_path / 'killed'
    killed.mkdir()
    data = source_file.read_bytes()[:keep_bytes]
    (killed / 'killed.mcap').write_bytes(data)
    return killed


@pytest.fixture(scope='module')
def complete(tmp_path_factory):
    path = tmp_path_factory.mktemp('bags') / 'complete'
    return _write_bag(path, 20_000)  # ~3.3 MB: three chunks of 1 MiB


def _chunk_ends(mcap_path):
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader
    ends, counts = [], []
    with mcap_path.open('rb') as f:
        for record in StreamReader(f, emit_chunks=True).records:
            if isinstance(record, Chunk):
                ends.append(f.tell())
                counts.append(record.message_end_time // 1_000_000 + 1)
    return ends, counts


@pytest.mark.parametrize('cut', ['inside_second_chunk', 'after_second_chunk', 'end_magic'])
def test_every_message_of_the_whole_chunks_comes_back(complete, tmp_path, cut):
    ends, counts = _chunk_ends(complete)
    assert len(ends) >= 3
    keep, expected = {'inside_second_chunk': (ends[1] - 1000, counts[0]),
                      'after_second_chunk': (ends[1] + 5, counts[1]),
                      'end_magic': (complete.stat().st_size - 3, 20_000)}[cut]
    killed = _killed_copy(complete, tmp_path, keep)
    result = bag_recover.recover(killed, tmp_path / 'out')
    assert result.counts == {'/joint_states': expected}
    assert _stamps(tmp_path / 'out') == [k * 1_000_000 for k in range(expected)]
    assert (tmp_path / 'out' / 'metadata.yaml').is_file()
    if cut != 'end_magic':
        assert result.stopped_by  # the cut is reported


def test_nothing_readable_is_an_error(complete, tmp_path):
    killed = _killed_copy(complete, tmp_path, 200)  # header and part of the first chunk
    with pytest.raises(bag_recover.RecoveryError, match='no readable message'):
        bag_recover.recover(killed, tmp_path / 'out')
    assert not (tmp_path / 'out').exists()  # no empty bag left behind


def test_a_truncated_bag_with_a_metadata_file_is_recovered_not_called_complete(
        complete, tmp_path, capfd):
    killed = _killed_copy(complete, tmp_path, complete.stat().st_size // 2)
    shutil.copy(complete.parent / 'metadata.yaml', killed / 'metadata.yaml')
    assert bag_recover.main([str(killed), '-o', str(tmp_path / 'out')]) == 0
    assert '/joint_states:' in capfd.readouterr().out


def test_cli_refuses_a_complete_bag_and_an_existing_output(complete, tmp_path, capfd):
    assert bag_recover.main([str(complete.parent)]) == 2
    assert 'nothing to recover' in capfd.readouterr().err
    killed = _killed_copy(complete, tmp_path, complete.stat().st_size // 2)
    (tmp_path / 'taken').mkdir()
    assert bag_recover.main([str(killed), '-o', str(tmp_path / 'taken')]) == 1
    assert 'exists' in capfd.readouterr().err
    assert bag_recover.main([str(killed)]) == 0
    out = capfd.readouterr().out
    assert '/joint_states:' in out and (tmp_path / 'killed_recovered' / 'metadata.yaml').is_file()
    shutil.rmtree(tmp_path / 'killed_recovered')


JOINT_STATE_SCHEMA = TYPESTORE.generate_msgdef('sensor_msgs/msg/JointState')[0].encode()


def _crafted(path, damage: str):
    """An MCAP file of a killed recording (no summary) that holds 10 joint states on
    /joint_states and one thing a recorder never writes (``damage``)."""
    from mcap.writer import Writer as McapWriter
    raw = TYPESTORE.serialize_cdr(_state(1), 'sensor_msgs/msg/JointState')
    with path.open('wb') as stream:
        writer = McapWriter(stream, use_chunking=False)  # each record as it comes
        writer.start(profile='ros2', library='test')
        if damage == 'a message before its channel':
            writer.add_message(7, log_time=0, data=raw, publish_time=0)
        schema = writer.register_schema('sensor_msgs/msg/JointState', 'ros2msg',
                                        JOINT_STATE_SCHEMA)
        metadata = {'offered_qos_profiles': 'garbage: [' if damage == 'garbage QoS' else ''}
        channel = writer.register_channel('/joint_states', 'cdr', schema, metadata)
        if damage == 'a channel defined twice':
            channel = writer.register_channel('/joint_states', 'cdr', schema, metadata)
        other = None
        if damage == 'a schema that is not UTF-8':
            other = writer.register_schema('my_msgs/msg/Thing', 'ros2msg', b'\xff\xfe int32 x')
        elif damage == 'an unknown type':
            other = writer.register_schema('my_msgs/msg/Thing', 'ros2msg', b'int32 x\n')
        elif damage == 'a definition that is no message definition':
            other = writer.register_schema('my_msgs/msg/Thing', 'ros2msg', b'{{{ !! x')
        if other is not None:
            thing = writer.register_channel('/thing', 'cdr', other)
            writer.add_message(thing, log_time=1, data=b'\x00\x01\x00\x00\x07\x00\x00\x00',
                               publish_time=1)
        for k in range(10):
            writer.add_message(channel, log_time=k * 1_000_000, data=raw, publish_time=0)
        # killed before finish(): no summary, no end magic
    return path


@pytest.mark.parametrize('damage, left_out', [
    ('a message before its channel', 'does not define before them'),
    ('garbage QoS', 'QoS profiles cannot be read'),
    ('a channel defined twice', None),
    ('a schema that is not UTF-8', 'definition cannot be used'),
    ('an unknown type', None),
    ('a definition that is no message definition', 'definition cannot be used'),
])
def test_a_crafted_recording_gives_every_message_that_can_be_typed(tmp_path, capfd, damage,
                                                                   left_out):
    source = _crafted(tmp_path / 'killed.mcap', damage)
    assert bag_recover.main([str(source), '-o', str(tmp_path / 'out')]) == 0
    out, err = capfd.readouterr()
    assert 'Traceback' not in err and '/joint_states: 10' in out, out + err
    with AnyReader([tmp_path / 'out'], default_typestore=TYPESTORE) as reader:  # it opens
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts['/joint_states'] == 10
    assert counts.get('/thing', 1) == 1  # a type of the user's comes along, if usable
    if left_out:
        assert 'left out: ' in out and left_out in out, out
    else:
        assert 'left out' not in out, out


def test_a_bag_whose_metadata_is_broken_is_not_called_complete(complete, tmp_path, capfd):
    bag = tmp_path / 'bag'
    shutil.copytree(complete.parent, bag)
    (bag / 'metadata.yaml').write_text('{{{ broken')
    assert not bag_recover.is_complete(bag)
    assert bag_recover.main([str(bag), '-o', str(tmp_path / 'out')]) == 0
    assert 'nothing to recover' not in capfd.readouterr().err
    assert len(_stamps(tmp_path / 'out')) == 20_000


def _with_a_chunk_declaring(path, declared_bytes: int):
    """A killed recording: 10 joint states in a sound chunk, then a zstd chunk of a few bytes
    that declares ``declared_bytes`` uncompressed (a crafted or damaged file)."""
    import struct

    import zstandard
    from mcap.writer import Writer as McapWriter
    raw = TYPESTORE.serialize_cdr(_state(1), 'sensor_msgs/msg/JointState')
    with path.open('wb') as stream:
        writer = McapWriter(stream, chunk_size=10 ** 6)
        writer.start(profile='ros2', library='test')
        schema = writer.register_schema('sensor_msgs/msg/JointState', 'ros2msg',
                                        JOINT_STATE_SCHEMA)
        channel = writer.register_channel('/joint_states', 'cdr', schema, {})
        for k in range(10):
            writer.add_message(channel, log_time=k * 1_000_000, data=raw, publish_time=0)
        writer._Writer__finalize_chunk()  # the chunk written whole, as a recorder does
        data = zstandard.compress(b'\x00' * 1000)
        compression = b'zstd'
        body = (struct.pack('<QQQI', 0, 0, declared_bytes, 0)
                + struct.pack('<I', len(compression)) + compression
                + struct.pack('<Q', len(data)) + data)
        stream.write(b'\x06' + struct.pack('<Q', len(body)) + body)
    return path


def test_a_chunk_that_declares_gigabytes_is_not_decompressed(tmp_path):
    """3.5 GB declared in a 1 kB chunk: the messages before it come back, the chunk is named,
    within a bounded address space."""
    source = _with_a_chunk_declaring(tmp_path / 'killed.mcap', 3_500_000_000)
    proc = subprocess.run([str(BIN / 'bag_recover'), str(source), '-o', str(tmp_path / 'out')],
                          capture_output=True, text=True, timeout=120, preexec_fn=bounded_memory)
    assert proc.returncode == 0, proc.stderr
    assert '/joint_states: 10' in proc.stdout and 'Traceback' not in proc.stderr
    assert 'declares 3500000000 bytes' in proc.stdout + proc.stderr, proc.stdout + proc.stderr
