"""bag_recover: rebuild a complete rosbag2 from the MCAP file of a recording that was killed.

A recording stopped by SIGKILL (or a power cut) leaves an MCAP file without its summary and
a bag folder without ``metadata.yaml``: ``ros2 bag info`` and the ``rosbags`` reader refuse
it. What it holds is still sound up to the last chunk written: the recorder (rosbags) keeps
messages in a pending chunk of up to 1 MiB and writes each chunk whole, so a kill loses the
pending chunk (about 0.9 s of the paper's experiment at 1.1 MB/s) and nothing before it.

This tool reads the file record by record (``mcap``'s stream reader, which needs no summary),
stops at the first truncated or damaged record, and writes every message before it, with its
topic, type, message definition and offered QoS, into a new, closed bag. If the bag lies in
an ``experiment`` run folder, the run's parameters.yaml is stored in the new bag like the
experiment does, so ``report`` reads it as any other run.

Run: ``bag_recover runs/NAME/bag`` -> ``runs/NAME/bag_recovered`` (``-o`` to choose).
"""
from __future__ import annotations

import argparse
import struct
import sys
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from rosbags.interfaces import Connection
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from scara_smc.experiment.bag import BAG_VERSION
from scara_smc.names import PARAMETERS_KEY
from scara_smc.params import errors, parameter_files

RUN_PARAMETERS_FILE = 'parameters.yaml'  # written by experiment beside bag/
# The largest chunk a recording's file may declare, uncompressed, bytes: the recorder
# (rosbags) writes chunks of about 1 MiB, ros2 bag's MCAP writer of 4 MiB by default. A
# chunk that declares more (a damaged or crafted file: 3.5 GB in 100 kB) is not
# decompressed; recovery stops before it, saying so.
MAX_CHUNK_BYTES = 64 * 2 ** 20


@dataclass
class Recovery:
    """What was read from the damaged file and written to the new bag."""

    source: Path
    output: Path
    bytes_total: int
    bytes_readable: int
    counts: dict[str, int] = field(default_factory=dict)
    first_ns: int | None = None
    last_ns: int | None = None
    stopped_by: str = ''  # why reading stopped early ('' when the file ended cleanly)
    # what was left out of the new bag, and why: a channel whose schema or definition
    # cannot be used, messages of a channel not (yet) defined, unreadable QoS profiles
    left_out: list[str] = field(default_factory=list)

    @property
    def messages(self) -> int:
        return sum(self.counts.values())

    @property
    def duration_s(self) -> float:
        if self.first_ns is None or self.last_ns is None:
            return 0.0
        return (self.last_ns - self.first_ns) * 1e-9


class RecoveryError(RuntimeError):
    """The bag cannot be recovered; the text says why."""


def mcap_file(bag: Path) -> Path:
    """The one .mcap file of a bag folder (or ``bag`` itself if it is a file)."""
    bag = Path(bag)
    if bag.is_file():
        return bag
    files = sorted(bag.glob('*.mcap'))
    if len(files) != 1:
        raise RecoveryError(f'{bag}: expected one .mcap file, found {len(files)}')
    return files[0]


def run_parameters(bag: Path) -> dict | None:
    """Every node's values from the experiment run folder holding ``bag``, if there is one."""
    folder = Path(bag).resolve()
    folder = folder.parent if folder.is_dir() else folder.parent.parent
    path = folder / RUN_PARAMETERS_FILE
    if not path.is_file():
        return None
    # a run in a namespace names its sections '/arm1/plant'
    return {section.rsplit('/', 1)[-1]: values
            for section, values in parameter_files.read_parameter_file(path).items()}


def recover(bag: Path, output: Path) -> Recovery:
    """Write every readable message of the (killed) recording ``bag`` into a new bag ``output``.

    Messages keep their log times and CDR bytes. Raises RecoveryError if ``output`` exists or
    nothing can be read.
    """
    source = mcap_file(bag)
    output = Path(output)
    if output.exists():
        raise RecoveryError(f'{output} exists: choose another output folder')
    result = Recovery(source, output, bytes_total=source.stat().st_size, bytes_readable=0)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    connections: dict[int, Connection | None] = {}  # channel id: the new bag's connection, or None
    unknown_channels: dict[int, int] = {}  # messages of a channel not defined before them
    typestore = get_typestore(Stores.ROS2_JAZZY)
    writer = Writer(output, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
    values = run_parameters(bag)
    if values is not None:
        writer.set_custom_data(PARAMETERS_KEY, yaml.safe_dump(values, sort_keys=True))
    writer.set_custom_data('scara_smc.recovered_from', str(source))
    writer.open()
    try:
        with source.open('rb') as stream:
            records = _records(stream, result.bytes_total)
            while True:
                try:
                    record = next(records)
                except StopIteration:
                    break
                except (McapError, EOFError, ValueError, KeyError, struct.error) as error:
                    result.stopped_by = f'{type(error).__name__}: {error}'.rstrip(': ')
                    break
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    if record.channel_id not in channels:
                        unknown_channels[record.channel_id] = unknown_channels.get(
                            record.channel_id, 0) + 1
                        continue
                    if record.channel_id not in connections:
                        connections[record.channel_id] = _connection(
                            writer, channels[record.channel_id], schemas, typestore, result)
                    connection = connections[record.channel_id]
                    if connection is None:
                        continue
                    topic = channels[record.channel_id].topic
                    writer.write(connection, record.log_time, record.data)
                    result.counts[topic] = result.counts.get(topic, 0) + 1
                    result.first_ns = (record.log_time if result.first_ns is None
                                       else min(result.first_ns, record.log_time))
                    result.last_ns = (record.log_time if result.last_ns is None
                                      else max(result.last_ns, record.log_time))
                    result.bytes_readable = stream.tell()
        for channel_id, channel in channels.items():  # topics that had no message yet
            if channel_id not in connections:
                connections[channel_id] = _connection(writer, channel, schemas, typestore,
                                                      result)
        result.left_out += [f'{count} message(s) of channel {channel_id}, which the file '
                            'does not define before them' for channel_id, count in
                            sorted(unknown_channels.items())]
        writer.close()
    except BaseException:
        _remove(output)
        raise
    if not result.messages:
        _remove(output)  # no empty bag left behind
        raise RecoveryError(f'{source}: no readable message '
                            f'({result.stopped_by or "the file holds none"})')
    return result


class ChunkTooLarge(McapError):
    """A chunk that declares more than MAX_CHUNK_BYTES uncompressed."""


def _records(stream, file_bytes: int):
    """The file's records, each chunk's expanded in place, the chunks checked before they are
    decompressed (ChunkTooLarge); no record longer than the file is read."""
    reader = StreamReader(stream, emit_chunks=True, validate_crcs=True,
                          record_size_limit=max(file_bytes, 1))
    for record in reader.records:
        if not isinstance(record, Chunk):
            yield record
            continue
        if record.uncompressed_size > MAX_CHUNK_BYTES:
            raise ChunkTooLarge(
                f'a chunk declares {record.uncompressed_size} bytes uncompressed in '
                f'{len(record.data)}, more than the {MAX_CHUNK_BYTES} a recording writes '
                '(bag_recover.MAX_CHUNK_BYTES): not decompressed')
        yield from breakup_chunk(record, validate_crc=True)


def _remove(output: Path) -> None:
    import shutil
    shutil.rmtree(output, ignore_errors=True)


def is_complete(bag: Path) -> bool:
    """True if ``bag`` is a closed bag: a metadata.yaml that the reader can use
    (bag_reading.read_bag's checks) and an MCAP file whose summary (written last, on
    close) reads back."""
    from mcap.reader import make_reader

    from scara_smc.records.bag_reading import BagError, checked_metadata
    try:
        checked_metadata(Path(bag))
        with mcap_file(bag).open('rb') as stream:
            return make_reader(stream).get_summary() is not None
    except (BagError, RecoveryError, McapError, EOFError, ValueError, KeyError, struct.error,
            OSError):
        return False


def _connection(writer: Writer, channel: Channel, schemas: dict[int, Schema], typestore,
                result: Recovery):
    """The new bag's connection for ``channel``: the one already made for its topic and
    type (a channel defined twice), or a new one; None, named in ``result.left_out``, when
    its schema is not in the readable part of the file or its definition cannot be used."""
    schema = schemas.get(channel.schema_id)
    if schema is None:
        result.left_out.append(f"topic '{channel.topic}': its schema {channel.schema_id} is "
                               'not in the readable part of the file')
        return None
    for connection in writer.connections:
        if connection.topic == channel.topic and connection.msgtype == schema.name:
            return connection
    profiles = channel.metadata.get('offered_qos_profiles')
    try:
        qos = parse_qos(profiles) if profiles else []
    except Exception:  # noqa: BLE001 (rosbags raises what the YAML or its fields give)
        result.left_out.append(f"topic '{channel.topic}': its QoS profiles cannot be read "
                               '(recorded without them)')
        qos = []
    try:
        msgdef = schema.data.decode()
        if schema.name not in typestore.fielddefs:  # a type of the user's: its hash from
            typestore.register(get_types_from_msg(msgdef, schema.name))  # the definition
        return writer.add_connection(channel.topic, schema.name, msgdef=msgdef,
                                     rihs01=typestore.hash_rihs01(schema.name),
                                     offered_qos_profiles=qos)
    except Exception as error:  # noqa: BLE001 (not UTF-8, or a definition rosbags refuses)
        result.left_out.append(f"topic '{channel.topic}' ({errors.shown(schema.name)}): "
                               f'its message definition cannot be used ({type(error).__name__}'
                               f': {errors.shown(str(error))}); its messages are left out')
        return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='bag_recover', description=__doc__.splitlines()[0])
    parser.add_argument('bag', type=Path, help='bag folder (or .mcap file) of a killed recording')
    parser.add_argument('-o', '--output', type=Path,
                        help='new bag folder (default: BAG_recovered beside BAG)')
    args = parser.parse_args(argv)
    if args.bag.is_dir() and is_complete(args.bag):
        print(f'bag_recover: {args.bag} is complete (metadata.yaml and a readable summary): '
              'nothing to recover', file=sys.stderr)
        return 2
    output = args.output or args.bag.resolve().with_name(args.bag.resolve().stem + '_recovered')
    try:
        result = recover(args.bag, output)
    except (RecoveryError, OSError) as error:
        print(f'bag_recover: {error}', file=sys.stderr)
        return 1
    lost = result.bytes_total - result.bytes_readable
    print(f'bag_recover: {result.messages} messages, {result.duration_s:.3f} s of recording, '
          f'into {result.output}')
    for topic, count in sorted(result.counts.items()):
        print(f'  {topic}: {count}')
    for what in result.left_out:
        print(f'  left out: {what}')
    print(f'  read {result.bytes_readable} of {result.bytes_total} bytes; {lost} bytes after '
          'the last whole message were unreadable'
          + (f' ({result.stopped_by})' if result.stopped_by else ''))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
