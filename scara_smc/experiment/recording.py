"""This process's side of a run: the observer and the built-in recorder (scara_smc.experiment.bag,
shared with the standalone ``recorder``), the drain, the checks of the bag, what each
process got from the kernel."""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Any, Callable

import yaml

from scara_smc.experiment.plan import (
    NODE_EXECUTABLES,
    OBSERVER_NAME,
    RECORDER,
    ExperimentError,
    RunPlan,
)
from scara_smc.names import PARAMETERS_KEY, scheduling_status_name
from scara_smc.params.node_parameters import RecorderNodeParameters

SCHEDULING_KEY = 'scara_smc.scheduling'  # custom_data entry: what each process got


# After the nodes stop, the recorder keeps taking messages until none came for DRAIN_QUIET s
# (counted from the newest one, which may have come while the nodes stopped), and for at
# least DRAIN_AFTER_STOP s after they stopped: the nodes exit only once every reliable
# reader acknowledged what they published, so what is left is this process's own taking.
DRAIN_QUIET = 0.3
DRAIN_AFTER_STOP = 0.1
DRAIN_TIMEOUT = 10.0
# After Ctrl-C or a failure, between the plant's stop and the others': what answers the
# plant's last samples is on its way within milliseconds, while a real-time trajectory goes
# on publishing its setpoints on schedule, so no quiet would come before its path ends.
STOPPED_RUN_DRAIN_TIMEOUT = 0.5


def add_custom_data(bag: Path, custom: dict[str, str]) -> None:
    """Add entries to the custom_data of a closed bag's metadata.yaml (what the built-in
    recorder writes itself), so that ``report`` reads the run's parameters from a bag
    recorded by ``ros2 bag record`` too."""
    from scara_smc.experiment.bag import update_metadata  # (rclpy and rosbags: when used)
    update_metadata(bag, lambda info: info.update(
        custom_data={**(info.get('custom_data') or {}), **custom}))


class Recording:
    """This process's side of a run: the observer (the graph's required subscriber), the
    built-in recorder or none (``ros2 bag record``), the threads that spin them, and rclpy.
    On exit, what is still arriving is taken, then the bag is closed."""

    def __init__(self, plan: RunPlan) -> None:
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        from scara_smc.experiment.bag import BagRecorder
        from scara_smc.experiment.graph_calls import ObserverRunner
        from scara_smc.experiment.observer import ExperimentObserver
        from scara_smc.nodes.runtime import refusal_message, schedule_worker_threads
        self.plan = plan
        self.recorder = None
        self.runner = None
        # in a namespace the plant's lock-step clock is <namespace>/clock, as its nodes take it
        from scara_smc.names import CLOCK
        clock = (['--ros-args', '-r', f'{CLOCK}:={plan.namespace}{CLOCK}'] if plan.namespace
                 else [])
        rclpy.init(args=clock, signal_handler_options=SignalHandlerOptions.NO)
        try:
            self.observer = ExperimentObserver(
                plan.streams, raw=not plan.use_ros2_bag,
                on_message=None if plan.use_ros2_bag else self._record,
                use_sim_time=plan.lock_step, name=OBSERVER_NAME, namespace=plan.namespace,
                plant_name=plan.node_name('plant'),
                lifecycle_nodes=[plan.node_name(node) for node in NODE_EXECUTABLES])
            self.custom = {PARAMETERS_KEY: yaml.safe_dump(plan.values, sort_keys=True),
                           'scara_smc.time_mode': plan.time_mode,
                           'scara_smc.samples': str(plan.samples)}
            if not plan.use_ros2_bag:
                self.recorder = BagRecorder(plan.bag_path, self.observer, plan.streams,
                                            self.custom)
            self.runner = ObserverRunner([self.observer])
            self.scheduling = schedule_worker_threads(RECORDER, plan.values[RECORDER],
                                                      report_dir=str(plan.run_dir))
            if self.scheduling.refused:
                message = f'{RECORDER}: {refusal_message(self.scheduling)}'
                if RecorderNodeParameters.from_values(plan.values[RECORDER]).scheduling.required:
                    raise ExperimentError(message)
                print(f'experiment: warning: {message}', file=sys.stderr, flush=True)
        except BaseException:
            self.close()
            raise

    def _record(self, topic: str, data) -> None:
        # (made before the runner spins; with ros2 bag record this is no callback)
        assert self.recorder is not None
        self.recorder.write(topic, data, self.observer.receive_time_ns())

    def drain(self, timeout: float = DRAIN_TIMEOUT) -> None:
        if self.recorder is not None:
            drain(self.recorder, timeout=timeout)

    def check(self) -> None:
        """ExperimentError once writing the bag failed (a full disk)."""
        if self.recorder is not None and self.recorder.failure is not None:
            raise ExperimentError(recording_failed(self.recorder))

    def set_custom_data(self, key: str, value: str) -> None:
        self.custom[key] = value
        if self.recorder is not None:
            self.recorder.set_custom_data(key, value)

    def close(self) -> None:
        from scara_smc.nodes.teardown import release_ros
        self.drain()
        if self.runner is not None:
            self.runner.stop()
        if self.recorder is not None:
            self.recorder.close()
        if self.runner is not None:
            self.runner.release()
        else:  # it was not made: the observer failed, or what came after it
            observer = getattr(self, 'observer', None)
            release_ros([observer] if observer is not None else [])

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def node_scheduling(recording: Recording) -> dict[str, Any]:
    """What each node's process reported it got from the kernel (its scheduling status on
    /diagnostics): a SchedulingOutcome, or the status's values if it reported none."""
    from scara_smc.rt.realtime import SchedulingOutcome
    outcomes = {}
    for node in NODE_EXECUTABLES:
        reported = status_values(recording.observer.latest_status(scheduling_status_name(node)))
        outcomes[node] = SchedulingOutcome.from_text(reported) if 'policy' in reported else reported
    return outcomes


def record_scheduling(recording: Recording, outcomes: dict[str, Any]) -> dict[str, dict]:
    """What each process got from the kernel (``outcomes``, node_scheduling, and this
    process's recorder threads), into the bag's custom data."""
    from scara_smc.rt.realtime import SchedulingOutcome
    # typed as the recorder's own entry (booleans, integers), not the statuses' text
    scheduling = {node: outcome.as_dict() if isinstance(outcome, SchedulingOutcome) else outcome
                  for node, outcome in outcomes.items()}
    scheduling[RECORDER] = recording.scheduling.as_dict()
    recording.set_custom_data(SCHEDULING_KEY, yaml.safe_dump(scheduling, sort_keys=True))
    return scheduling


def warn_scheduling(outcomes: dict[str, Any]) -> None:
    """One console line per node process whose scheduling was refused or is a risk
    (``outcomes``, node_scheduling): the nodes say it in their own logs only (the
    recorder's is said on the console when it starts)."""
    from scara_smc.nodes.runtime import refusal_message
    from scara_smc.rt.realtime import SchedulingOutcome
    for node, outcome in outcomes.items():
        if not isinstance(outcome, SchedulingOutcome):
            continue
        for message in ([refusal_message(outcome)] if outcome.refused else []) + (
                [outcome.caution()] if outcome.caution() else []):
            print(f'experiment: warning: {node}: {message}', file=sys.stderr, flush=True)


def finish_bag(plan: RunPlan, recording: Recording) -> None:
    """After the graph stopped and the bag was closed: fail on a recording error, give a
    ``ros2 bag`` bag what the built-in recorder writes itself, check the counts per stream."""
    recording.check()
    if plan.use_ros2_bag:
        if not (plan.bag_path / 'metadata.yaml').is_file():
            raise ExperimentError(f'ros2 bag record left no metadata.yaml in {plan.bag_path} '
                                  f"(log: {plan.logs / 'ros2_bag.log'})")
        add_custom_data(plan.bag_path, recording.custom)
    if recording.recorder is not None:
        check_counts(plan.streams, plan.samples, plan.lock_step, recording.recorder.counts)


def missing_messages(recording: Recording, published: dict[str, int]) -> dict[str, int]:
    """What the nodes say they ``published`` and the bag does not hold (real time: a writer's
    KEEP_LAST history overwritten before the recorder took it, after a stall)."""
    if recording.recorder is None:
        return {}
    from scara_smc.experiment.bag import missing_messages as missing
    return missing(published, recording.recorder.counts)


def check_counts(streams, samples: int, lock_step: bool, recorded: dict[str, int]) -> None:
    """What a run promises: never more messages on a per-period topic than the run has
    samples for it and, in lock-step, exactly that many. ExperimentError naming the topic."""
    for stream in streams:
        if not stream.per_period:
            continue
        count, expected = recorded.get(stream.topic, 0), stream.expected(samples)
        if count > expected:
            raise ExperimentError(
                f'{count} messages on {stream.topic} where the run has {expected} samples: '
                'another publisher on the domain '
                f"(ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')})")
        if lock_step and count < expected:
            raise ExperimentError(f'{count} messages on {stream.topic} where lock-step '
                                  f'promises {expected}: the bag is incomplete')


def recording_failed(recorder) -> str:
    """One line: why the bag stopped, and how to read what it holds."""
    error = recorder.failure
    return (f'recording failed: {error.strerror or error} ({recorder.path}); the nodes are '
            f'stopped; what was written before: bag_recover {recorder.path}')


def status_values(status: dict | None) -> dict:
    """The key-values of a diagnostic status, without the observer's _message and _level."""
    return {k: v for k, v in (status or {}).items() if not k.startswith('_')}


def drain(recorder, clock: Callable[[], float] = time.monotonic,
          sleep: Callable[[float], None] = time.sleep, timeout: float = DRAIN_TIMEOUT) -> None:
    """Keep recording until what is already on its way has arrived (writers are gone): no
    message for DRAIN_QUIET s since ``recorder.last_message_time`` (``clock``'s time), and
    DRAIN_AFTER_STOP s at least; ``timeout`` s at most."""
    start = clock()
    while (now := clock()) - start < timeout:
        if now - start >= DRAIN_AFTER_STOP and now - recorder.last_message_time > DRAIN_QUIET:
            return
        sleep(0.02)

