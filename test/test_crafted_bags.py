"""Bags that are damaged, crafted or hold no experiment: report reads what can be read and
refuses the rest in one line naming why (exit 2), with no traceback, within a time and a
memory bound."""
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from graph_support import BIN, bounded_memory
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from scara_smc.names import PARAMETERS_KEY
from scara_smc.params import parameter_files
from scara_smc.records.bag_reading import read_bag

STORE = get_typestore(Stores.ROS2_JAZZY)
JOINT_STATE = 'sensor_msgs/msg/JointState'
TIMEOUT_S = 120


def joint_state(stamp_ns: int, q=(1.7, 1.6)):
    types = STORE.types
    stamp = types['builtin_interfaces/msg/Time'](sec=stamp_ns // 10 ** 9,
                                                  nanosec=stamp_ns % 10 ** 9)
    return types[JOINT_STATE](
        header=types['std_msgs/msg/Header'](stamp=stamp, frame_id=''),
        name=['base_joint', 'elbow_joint'], position=np.array(q, dtype=float),
        velocity=np.zeros(2), effort=np.zeros(2))


def nameless_joint_state(stamp_ns: int):
    """A joint state that names no joint and carries no value."""
    msg = joint_state(stamp_ns)
    msg.name, msg.position, msg.velocity, msg.effort = [], np.zeros(0), np.zeros(0), np.zeros(0)
    return msg


def write_bag(folder: Path, messages=None, msgtype: str = JOINT_STATE,
              custom: dict[str, str] | None = None) -> Path:
    """A closed rosbag2 (MCAP) with ``messages`` on /joint_states (100 joint states, 1 ms
    apart, by default)."""
    if messages is None:
        messages = [joint_state(k * 1_000_000) for k in range(100)]
    with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection('/joint_states', msgtype, typestore=STORE)
        for key, value in (custom or {}).items():
            writer.set_custom_data(key, value)
        for k, msg in enumerate(messages):
            writer.write(connection, k + 1, STORE.serialize_cdr(msg, msgtype))
    return folder


def storage_file(bag: Path) -> Path:
    return next(bag.glob('*.mcap'))


def edit_metadata(change):
    def edit(bag: Path) -> None:
        path = bag / 'metadata.yaml'
        document = yaml.safe_load(path.read_text())
        change(document['rosbag2_bagfile_information'])
        path.write_text(yaml.safe_dump(document))
    return edit


def loop_to_itself(bag: Path) -> None:
    path = storage_file(bag)
    path.unlink()
    path.symlink_to(path)


def directory_instead(bag: Path) -> None:
    path = storage_file(bag)
    path.unlink()
    path.mkdir()


def fifo_metadata(bag: Path) -> None:
    (bag / 'metadata.yaml').unlink()
    os.mkfifo(bag / 'metadata.yaml')


ALIAS_BOMB = 'a: &a ["x","x","x","x","x","x","x","x","x"]\n' + ''.join(
    f'{chr(98 + k)}: &{chr(98 + k)} [*{chr(97 + k)},*{chr(97 + k)},*{chr(97 + k)},'
    f'*{chr(97 + k)},*{chr(97 + k)},*{chr(97 + k)},*{chr(97 + k)},*{chr(97 + k)}]\n'
    for k in range(9))

# (what is done to a closed bag of 100 joint states, what the refusal says)
DAMAGED = {
    'empty storage file': (lambda b: storage_file(b).write_bytes(b''), 'is empty'),
    'truncated storage file': (lambda b: storage_file(b).write_bytes(
        storage_file(b).read_bytes()[:3000]), 'cannot be read'),
    'garbage storage file': (lambda b: storage_file(b).write_bytes(b'x' * 1000),
                             'cannot be read'),
    'storage file outside the bag': (edit_metadata(lambda i: i.update(
        relative_file_paths=['../../etc/passwd'])), 'cannot be opened'),
    'storage file missing': (edit_metadata(lambda i: i.update(
        relative_file_paths=['nothing.mcap'])), 'cannot be opened'),
    'no storage file named': (edit_metadata(lambda i: i.update(relative_file_paths=[])),
                              'names no storage file'),
    'symlink loop': (loop_to_itself, 'cannot be opened'),
    'a folder as storage file': (directory_instead, 'not a regular file'),
    'metadata missing': (lambda b: (b / 'metadata.yaml').unlink(), 'no metadata.yaml'),
    'metadata a FIFO': (fifo_metadata, 'no metadata.yaml'),
    'metadata not YAML': (lambda b: (b / 'metadata.yaml').write_text('{{{ x'),
                          'not valid YAML'),
    'metadata empty': (lambda b: (b / 'metadata.yaml').write_text(''),
                       'no rosbag2_bagfile_information'),
    'metadata a list': (lambda b: (b / 'metadata.yaml').write_text('- 1\n'),
                        'no rosbag2_bagfile_information'),
    'metadata an alias bomb': (lambda b: (b / 'metadata.yaml').write_text(ALIAS_BOMB),
                               'aliases'),
    'metadata too large': (lambda b: (b / 'metadata.yaml').write_text(
        '#' * (parameter_files.MAX_PARAMETER_FILE_BYTES + 1)), 'bytes'),
    'version 99': (edit_metadata(lambda i: i.update(version=99)), 'version 99'),
    'version a string': (edit_metadata(lambda i: i.update(version='nine')), 'version'),
}

# (the messages on /joint_states, their type, what the refusal says)
NO_EXPERIMENT = {
    'another type on joint_states': (
        [STORE.types['std_msgs/msg/String'](data='x')] * 5, 'std_msgs/msg/String',
        'no joint states'),
    'no message': ([], JOINT_STATE, 'no joint states'),
    'one sample': ([joint_state(0)], JOINT_STATE, 'no metrics'),
    'two samples': ([joint_state(0), joint_state(1_000_000)], JOINT_STATE, 'no metrics'),
    'NaN positions': ([joint_state(k * 1_000_000, (float('nan'), 1.0)) for k in range(50)],
                      JOINT_STATE, 'no metrics'),
    'stamps backwards': ([joint_state((50 - k) * 1_000_000) for k in range(50)], JOINT_STATE,
                         'no metrics'),
    'one stamp repeated': ([joint_state(5_000_000)] * 50, JOINT_STATE, 'no metrics'),
    'no joint names': ([nameless_joint_state(k * 1_000_000) for k in range(50)], JOINT_STATE,
                       "not the arm's two"),
}


def report(bag: Path, out: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / 'report'), str(bag), '-o', str(out), '--no-animation'],
                          capture_output=True, text=True, timeout=TIMEOUT_S,
                          preexec_fn=bounded_memory)


def assert_refused(proc: subprocess.CompletedProcess, bag: Path, why: str) -> None:
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and lines[0].startswith(f'report: {bag}'), proc.stderr
    assert why in lines[0], proc.stderr


@pytest.mark.parametrize('case', list(DAMAGED))
def test_a_damaged_bag_is_refused_in_one_line(tmp_path, case):
    damage, why = DAMAGED[case]
    bag = write_bag(tmp_path / 'bag')
    damage(bag)
    assert_refused(report(bag, tmp_path / 'out'), bag, why)
    assert not (tmp_path / 'out' / 'metrics.json').exists()


@pytest.mark.parametrize('case', list(NO_EXPERIMENT))
def test_a_bag_that_holds_no_experiment_is_refused_in_one_line(tmp_path, case):
    messages, msgtype, why = NO_EXPERIMENT[case]
    bag = write_bag(tmp_path / 'bag', messages, msgtype)
    assert_refused(report(bag, tmp_path / 'out'), bag, why)


def test_a_topic_of_another_type_is_left_out_and_named(tmp_path):
    messages, msgtype, _ = NO_EXPERIMENT['another type on joint_states']
    contents = read_bag(write_bag(tmp_path / 'bag', messages, msgtype))
    assert contents.topics == {}
    assert contents.problems == ['/joint_states holds std_msgs/msg/String, not '
                                 'sensor_msgs/msg/JointState: left out']


@pytest.mark.parametrize('stored, why', [
    ('{{{', 'not valid YAML'),
    ('[1, 2]', 'not a mapping of nodes'),
    ('plant: [1, 2]', 'not a mapping of parameters'),
    ('plant: {period: 0.0}', "'period'"),
])
def test_run_parameters_the_definitions_refuse_are_not_used_and_named(tmp_path, stored, why):
    contents = read_bag(write_bag(tmp_path / 'bag', custom={PARAMETERS_KEY: stored}))
    assert not (contents.parameters or {}).get('plant')
    assert len(contents.problems) == 1 and why in contents.problems[0], contents.problems
    assert len(contents.topics['/joint_states']) == 100  # the messages are read all the same


@pytest.mark.parametrize('enabled', [True, False])
def test_reading_a_bag_leaves_the_garbage_collector_as_it_found_it(tmp_path, enabled):
    """The collector is paused while the messages are built, and given back as it was, also
    when the bag is refused."""
    import gc

    from scara_smc.records.bag_analysis import read_record
    from scara_smc.records.bag_reading import BagError
    good = write_bag(tmp_path / 'good')
    damaged = write_bag(tmp_path / 'damaged')
    storage_file(damaged).write_bytes(b'not an mcap file')
    was = gc.isenabled()
    (gc.enable if enabled else gc.disable)()
    try:
        assert len(read_bag(good).topics['/joint_states']) == 100
        assert gc.isenabled() == enabled
        with pytest.raises(BagError):
            read_record(damaged)
        assert gc.isenabled() == enabled
    finally:
        (gc.enable if was else gc.disable)()
