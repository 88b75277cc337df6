"""Readers that are not part of the graph cannot stop or slow the lock-step loop into
failure; the graph's own recorder loses nothing even when it stalls."""
import os
import select
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from graph_support import SEPARATE, GraphProcesses, parameter_file
from rclpy.node import Node
from sensor_msgs.msg import JointState

from scara_smc.experiment.graph_calls import ObserverRunner, wait_until
from scara_smc.experiment.lifecycle_watch import bring_up
from scara_smc.experiment.observer import ExperimentObserver, start_experiment
from scara_smc.names import JOINT_STATES
from scara_smc.nodes.qos import (
    LOCK_STEP_HISTORY_DEPTH,
    RECORDER_MAX_LAG,
    RECORDER_PROGRESS_EVERY,
    stream_qos,
)
from scara_smc.nodes.streams import experiment_streams
from scara_smc.params import build, parameters
from scara_smc.params.node_parameters import typed

# more samples than a writer's history holds, so that a reader that never acknowledges
# would fill it
CRUISE_DURATION = 5.0

# helper programs, each a process of its own
HELPERS = Path(__file__).resolve().parent / 'helpers'


pytestmark = pytest.mark.usefixtures('ros_context')  # rclpy for the whole module


class Counter(Node):
    """Counts /joint_states as a bystander (not the plant's required subscriber)."""

    def __init__(self) -> None:
        super().__init__('joint_state_counter')
        self.count = 0
        self.create_subscription(JointState, JOINT_STATES, self._on_state,
                                 stream_qos('lock_step'))

    def _on_state(self, msg) -> None:
        self.count += 1


def test_suspended_and_hoarding_readers_cannot_stop_the_loop_nor_the_recorder_lose(tmp_path):
    path = {'cruise_duration': CRUISE_DURATION}
    samples = build.sample_count(0.001, build.path(typed('trajectory', parameters.node_values(
        'trajectory', overrides={f'path.{k}': v for k, v in path.items()})).path).duration) + 1
    assert samples > LOCK_STEP_HISTORY_DEPTH
    foreign = {}
    for kind in ('hoard', 'echo'):
        foreign[kind] = subprocess.Popen([sys.executable, str(HELPERS / 'foreign_reader.py'), kind],
                                         stdout=subprocess.PIPE, text=True)
    stalled, release = threading.Event(), threading.Event()
    stall_at = 2 * RECORDER_PROGRESS_EVERY

    def on_message(topic, msg):
        if topic == JOINT_STATES and not stalled.is_set() and msg.header.stamp.nanosec \
                == (stall_at - 1) * 1_000_000:
            stalled.set()
            release.wait(timeout=30.0)  # the recorder stalls here

    observer = ExperimentObserver(experiment_streams('joint_state', lock_step=True),
                                  on_message=on_message)
    counter = Counter()
    runner, counter_runner = ObserverRunner([observer]), ObserverRunner([counter])
    graph = None
    try:
        for kind, proc in foreign.items():
            assert is_ready(proc, 60.0), f'the {kind} reader was not ready in 60 s'
        params = parameter_file(tmp_path / 'p.yaml', {'path': path}, plant={
            'lock_step_timeout': 30.0, 'autostart': False})  # longer than the stall
        graph = GraphProcesses(SEPARATE, params, tmp_path)
        # configured (its writers built, as a manager would), before a reader is stopped
        bring_up(observer, '/plant', 'inactive', 30.0, alive=graph.check_alive)
        wait_until(lambda: counter.count_subscribers(JOINT_STATES) >= 5, 30.0,
                   lambda: 'readers not discovered', alive=graph.check_alive)
        time.sleep(1.0)  # the foreign readers matched by the plant's writer as well
        os.kill(foreign['echo'].pid, signal.SIGSTOP)
        start_experiment(observer, connect_timeout=30.0, settle=0.2, alive=graph.check_alive)
        wait_until(stalled.is_set, 60.0, lambda: f'recorder never reached {stall_at}',
                   alive=graph.check_alive)
        # the plant goes on only as far as the recorder's reported progress allows
        seen = -1
        while counter.count != seen:
            seen = counter.count
            time.sleep(0.5)
        limit = RECORDER_MAX_LAG + stall_at + 1
        assert stall_at < counter.count <= limit, counter.count  # on past the stall, bounded
        release.set()
        wait_until(lambda: observer.samples_complete(samples), 300.0,  # slow: DDS repairs
                   lambda: f'incomplete: {observer.counts}', alive=graph.check_alive)
        for stream in observer.streams:
            assert observer.count(stream.topic) == stream.expected(samples), stream.topic
        # a reader that keeps up loses nothing either (its last sample may still be on its way)
        wait_until(lambda: counter.count >= samples, 30.0,
                   lambda: f'bystander has {counter.count} of {samples}')
        assert counter.count == samples
        # the plant ends the run on the controller's answer to the last sample, which may
        # come after every reader has that sample
        complete = f'experiment complete: {samples} samples'
        wait_until(lambda: complete in graph.log('plant'), 30.0,
                   lambda: f"the plant's log does not end the run: {graph.log('plant')}",
                   alive=graph.check_alive)
        log = graph.log('plant')
        assert 'Failed to publish' not in log and 'Traceback' not in log
    finally:
        release.set()
        if graph is not None:
            graph.stop()
        runner.stop()
        counter_runner.stop()
        observer.destroy_node()
        counter.destroy_node()
        for proc in foreign.values():
            # killed as it is, suspended or not: a reader let run again before the kill may
            # start opening a shared-memory port and die half-way through, and a participant
            # created later that opens that port waits for its initialisation for ever
            proc.kill()
            proc.wait()


def is_ready(proc: subprocess.Popen, timeout: float = 30.0) -> bool:
    """True once a foreign reader says 'ready' (its node and reader exist), False if it has
    not within ``timeout`` s: bounded, never a read that waits for ever."""
    readable, _, _ = select.select([proc.stdout], [], [], timeout)
    return bool(readable) and proc.stdout.readline().strip() == 'ready'


def start_latched_reader() -> subprocess.Popen:
    """The 'latched' foreign reader, started again once if it is not ready in time: a new
    participant can wait for ever inside its creation on a shared-memory port that a
    participant killed by the test before (SIGSTOP, SIGKILL) left locked."""
    for _ in range(2):
        proc = subprocess.Popen([sys.executable, str(HELPERS / 'foreign_reader.py'), 'latched'],
                                stdout=subprocess.PIPE, text=True)
        if is_ready(proc):
            return proc
        proc.kill()
        proc.wait()
    raise AssertionError('the latched reader was not ready twice in 30 s')


def test_a_reader_that_can_never_be_matched_does_not_hold_the_start_and_is_named(tmp_path):
    """A transient-local reader of /joint_states (the plant's writer is volatile: DDS never
    matches them) must not keep the plant's first sample waiting for it: the run goes on and
    the plant's log names the reader it does not wait for."""
    samples = build.sample_count(0.001, build.path(typed('trajectory', parameters.node_values(
        'trajectory')).path).duration) + 1
    latched = start_latched_reader()
    observer = ExperimentObserver(experiment_streams('joint_state', lock_step=True))
    runner = ObserverRunner([observer])
    graph = None
    try:
        params = parameter_file(tmp_path / 'p.yaml', plant={'autostart': False})
        graph = GraphProcesses(SEPARATE, params, tmp_path)
        # configured (its writers built), the plant has discovered the reader (DDS says it
        # cannot match it) before the start
        bring_up(observer, '/plant', 'inactive', 30.0, alive=graph.check_alive)
        wait_until(lambda: 'requesting incompatible QoS' in graph.log('plant'), 60.0,
                   lambda: 'the plant never discovered the latched reader',
                   alive=graph.check_alive)
        start_experiment(observer, connect_timeout=30.0, settle=0.2, alive=graph.check_alive)
        wait_until(lambda: observer.samples_complete(samples), 120.0,
                   lambda: f'incomplete: {observer.counts}', alive=graph.check_alive)
        # the reader's node name may reach the plant's graph after the start (DDS repairs a
        # lost discovery sample at its next heartbeat): the plant names it once it has it
        named = 'not waiting for /foreign_latched on /joint_states: its QoS can never match'
        wait_until(lambda: named in graph.log('plant'), 30.0,
                   lambda: f"the plant's log does not name the reader: {graph.log('plant')}",
                   alive=graph.check_alive)
        assert 'reader(s) of no known node' not in graph.log('plant')
    finally:
        if graph is not None:
            graph.stop()
        runner.stop()
        observer.destroy_node()
        latched.kill()
        latched.wait()
