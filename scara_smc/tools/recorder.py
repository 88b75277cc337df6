"""``recorder -o BAG``: the experiment's topics into a rosbag2 MCAP bag until Ctrl-C.

The bag is written by scara_smc.experiment.bag, as the experiment tool writes its own inside
its process. The recorder's node is /scara_smc_recorder: nodes started with ``-p
required_subscriber:=/scara_smc_recorder`` wait for it before their first sample (and, in
lock-step, whenever it falls behind), so the bag starts at sample 0.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import time
from pathlib import Path

import rclpy
import yaml
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rosbags.rosbag2 import WriterError

from scara_smc import entry
from scara_smc.experiment.bag import BagRecorder, header_stamp_ns, missing_messages
from scara_smc.experiment.recording import recording_failed
from scara_smc.names import JOINT_STATES, PARAMETERS_KEY
from scara_smc.params.arguments import new_folder

RECORDER_NODE = 'scara_smc_recorder'
PARAMETER_TIMEOUT = 4.0  # s to wait for a node's parameter service
IN_FLIGHT_TIMEOUT = 2.0  # s, at most, to take what was published before the stop
FAILURE_POLL_S = 0.1  # s between two looks at the recording (a full disk stops it)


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
    if entry.signal_received():  # taken before, its exception swallowed on the way
        stop.set()
    from scara_smc.experiment.graph_calls import ObserverRunner
    from scara_smc.experiment.observer import ExperimentObserver
    from scara_smc.nodes.command_line import command_line_values
    from scara_smc.nodes.ros_env import rcl_domain_id, use_discovery_profile, use_localhost_ros
    from scara_smc.nodes.runtime import refusal_message, schedule_worker_threads
    from scara_smc.nodes.streams import recorded_streams
    from scara_smc.nodes.teardown import release_ros
    from scara_smc.params.errors import ParameterError
    args, ros_args = _arguments(list(sys.argv[1:] if argv is None else argv))
    # the recording threads below the loop in real time (the recorder section; the files and
    # -p values of --ros-args apply), as inside experiment; checked before anything starts
    try:
        values = {**command_line_values('recorder', ['recorder', *ros_args]),
                  'time_mode': args.time_mode}
    except ParameterError as error:
        print(f'recorder: {error}', file=sys.stderr, flush=True)
        return 2
    try:
        rcl_domain_id(os.environ.get('ROS_DOMAIN_ID', ''))  # one Fast DDS can open
    except ValueError as error:
        print(f'recorder: {error}', file=sys.stderr, flush=True)
        return 2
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
        release_ros([observer])
        return 2
    runner = ObserverRunner([observer])
    scheduling = schedule_worker_threads('recorder', values)
    if scheduling.refused:
        print(f'recorder: warning: {refusal_message(scheduling)}', file=sys.stderr, flush=True)
    graph_parameters: dict[str, dict] = {}
    code = 0
    try:
        while not stop.is_set() and observer.missing_connections(include_start=False):
            stop.wait(0.05)
        recorder.open_topics({s.topic: observer.resolved_topic(s.topic) for s in streams})
        print(f'recorder: recording {len(streams)} topics to {args.output}', flush=True)
        read_graph_parameters(observer, graph_parameters, PARAMETER_TIMEOUT)
        if too_large := bag_too_large(graph_parameters, args.output):
            print(f'recorder: {too_large}; stopping before the disk fills', file=sys.stderr,
                  flush=True)
            code = 1
            stop.set()
        while not stop.wait(FAILURE_POLL_S):  # a full disk stops the recording at once
            if recorder.failure is not None:
                break
    finally:
        _close(observer, runner, recorder, graph_parameters, args.output)
        if lock_step and first_stamp_ns and first_stamp_ns[0] > 0:
            print(f'recorder: warning: the bag starts at t = {first_stamp_ns[0] * 1e-9:.3f} s: '
                  'the plant started before this recorder was connected; for a bag from '
                  f'sample 0 start the nodes with -p required_subscriber:=/{RECORDER_NODE}',
                  file=sys.stderr, flush=True)
        runner.release()
    if recorder.failure is not None:
        print(f'recorder: {recording_failed(recorder)}', file=sys.stderr, flush=True)
        return 1
    return code


def bag_too_large(graph_parameters: dict[str, dict], output) -> str | None:
    """Why the run the nodes are configured for does not fit on ``output``'s disk (as
    experiment checks before a run), or None (it fits, or the parameters are not known)."""
    from scara_smc.experiment.plan import size_check
    if not (graph_parameters.get('plant') and graph_parameters.get('trajectory')):
        return None
    try:
        problem, _ = size_check(graph_parameters, Path(output), timeout=float('inf'))
    except (KeyError, ValueError, TypeError):  # values of another version: not checked
        return None
    return problem


def _arguments(argv: list[str]) -> tuple[argparse.Namespace, list[str]]:
    """The recorder's own arguments and the ROS arguments (from ``--ros-args`` on)."""
    ros_args = argv[argv.index('--ros-args'):] if '--ros-args' in argv else []
    parser = argparse.ArgumentParser(prog='recorder',
                                     description=' '.join((main.__doc__ or '').split()))
    parser.add_argument('-o', '--output', required=True, type=new_folder,
                        help='bag folder to create (it must not exist)')
    parser.add_argument('--time-mode', choices=['lock_step', 'real_time'], default='lock_step')
    parser.add_argument('--command-interface', choices=['joint_state', 'float64_multi_array'],
                        default='joint_state')
    return parser.parse_args(argv[:len(argv) - len(ros_args)]), ros_args


def _close(observer, runner, recorder: BagRecorder, graph_parameters: dict[str, dict],
           output) -> None:
    """Take what the nodes say they published and is still on its way (a loaded host), the
    parameters not read at the start, then close the bag and say what it misses."""
    deadline = time.monotonic() + IN_FLIGHT_TIMEOUT
    while (missing_messages(observer.published_counts(), recorder.counts)
           and time.monotonic() < deadline):
        time.sleep(0.02)
    unread = read_graph_parameters(observer, graph_parameters, PARAMETER_TIMEOUT / 4)
    for kind, problem in unread.items():
        print(f'recorder: warning: the parameters of {kind} are not in the bag ({problem}); '
              'report assumes the package defaults for it', file=sys.stderr, flush=True)
    recorder.set_custom_data(PARAMETERS_KEY, yaml.safe_dump(graph_parameters, sort_keys=True))
    runner.stop()
    recorder.close()
    print(f'recorder: {sum(recorder.counts.values())} messages in {output}', flush=True)
    if recorder.failure is not None:  # what is missing is what came after the failure
        return
    for line in losses(observer.published_counts(), recorder.counts):
        print(f'recorder: warning: {line}', file=sys.stderr, flush=True)


def read_graph_parameters(observer: Node, into: dict[str, dict],
                          timeout: float) -> dict[str, str]:
    """Each graph node's parameters not in ``into`` yet (its own, as
    parameter_definitions.yaml declares them) through its parameter service, into ``into``
    by node kind, as experiment stores the run's in the bag; the nodes that did not answer,
    with why."""
    from scara_smc.experiment.graph_calls import GraphTimeout, node_parameters
    from scara_smc.nodes.graph import graph_node_name
    from scara_smc.params.definitions import NODE_NAMES, definitions_for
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
