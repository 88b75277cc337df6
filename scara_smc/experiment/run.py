"""The run's phases: connect and start, progress until complete, the facts of the run."""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Any, Callable

from scara_smc.experiment.external import await_external
from scara_smc.experiment.plan import ExperimentError, RunPlan, discovery_settings
from scara_smc.experiment.processes import (
    GraphChildren,
    Supervisor,
    interrupts_held,
    runaway_reports,
)
from scara_smc.experiment.recording import (
    Recording,
    finish_bag,
    missing_messages,
    node_scheduling,
    record_scheduling,
    status_values,
    warn_scheduling,
)
from scara_smc.names import CONTROLLER_LOOP, PLANT_LOOP, TRAJECTORY_SETPOINTS
from scara_smc.registry import PLANT

# Wall-clock limits, s: discovery of the whole graph; the wait before ~/start once every
# stream has a publisher (none: each node holds its first sample until this process's
# readers are matched, required_subscriber, and the plant refuses ~/start until its own
# links are, so the request is repeated until accepted); the wait for the last messages and
# diagnostics after a real-time run
CONNECT_TIMEOUT = 30.0
START_SETTLE_TIME = 0.0
SETTLE_TIME = 0.3

# s of wall time without a message on a per-period stream while a real-time run goes on:
# the graph's writers no longer send to this process (seen after this process was stopped for
# seconds: nothing came again), so the run is stopped instead of waiting for its --timeout
REAL_TIME_SILENCE_LIMIT = 5.0
# In lock-step the plant waits up to lock_step_timeout for each command (then fails the run
# itself): silence for this many times as long means the plant is stalled too (stopped,
# frozen), and the run is stopped instead of waiting out --timeout.
LOCK_STEP_SILENCE_FACTOR = 2.0
SILENCE_LOOK_GAP = 1.0  # s between two looks (every 50 ms) that restarts the watch

PROGRESS_INTERVAL = 0.5
PROGRESS_RATE_AFTER = 0.5  # s of wall time before the real-time factor is shown

PROGRESS_LOG_SHARE = 0.25  # not on a terminal: a progress line every quarter of the run


class Progress:
    """The run's simulated time on a tqdm bar, with the real-time factor once it means
    something (not in the first instant, where a few samples would read as hundreds x)."""

    def __init__(self, total_samples: int, period: float, quiet: bool,
                 terminal: bool | None = None) -> None:
        from tqdm import tqdm
        self.period = period
        self.total_samples = total_samples
        # not a terminal (a log file, CI): whole lines at every PROGRESS_LOG_SHARE of the run
        # instead of a bar redrawn with carriage returns
        self.lines = not quiet and not (sys.stderr.isatty() if terminal is None else terminal)
        self.logged_step = -1  # the last step of PROGRESS_LOG_SHARE logged; 0 is t = 0
        self.bar = tqdm(total=round((total_samples - 1) * period, 9), unit='s',
                        disable=quiet or self.lines,
                        file=sys.stderr, mininterval=PROGRESS_INTERVAL, leave=True,
                        bar_format='  t = {n:7.3f} / {total:.3f} s |{bar:20}| '
                                   '{percentage:3.0f}%  {desc}')
        self.started = time.monotonic()
        self.show(0)

    def show(self, samples: int) -> None:
        """``samples`` of the run are out (more than the run has, from a second plant on
        the domain, show as the end: the run's own checks name that publisher)."""
        sim = max(min(samples, self.total_samples) - 1, 0) * self.period
        elapsed = time.monotonic() - self.started
        rate = (f'{sim / elapsed:5.2f}x real time' if elapsed >= PROGRESS_RATE_AFTER
                else '  -   real time')
        total = (self.total_samples - 1) * self.period
        share = sim / total if total > 0 else 1.0
        step = math.floor(share / PROGRESS_LOG_SHARE + 1e-9)
        if self.lines and step > self.logged_step:
            self.logged_step = step
            print(f'experiment: t = {sim:.3f} / {total:.3f} s ({share:.0%}), {rate.strip()}',
                  file=sys.stderr, flush=True)
        self.bar.set_description_str(rate, refresh=False)
        self.bar.update(sim - self.bar.n)

    def close(self) -> None:
        self.bar.close()


def connect_and_start(plan: RunPlan, recording: Recording, alive: Supervisor) -> None:
    """Wait for the graph and the recorder to be connected, then start the plant."""
    from scara_smc.experiment.graph_calls import GraphTimeout, wait_until
    from scara_smc.experiment.lifecycle_watch import bring_up
    from scara_smc.experiment.observer import start_experiment
    observer = recording.observer
    try:
        # every node's transitions are watched before the run makes any: one it does not
        # make (a deactivate, a cleanup, a shutdown) fails the run
        wait_until(lambda: not observer.transitions.unmatched(), CONNECT_TIMEOUT,
                   lambda: 'no lifecycle transition events from '
                   + ', '.join(observer.transitions.unmatched())
                   + f' after {CONNECT_TIMEOUT:g} s', alive=alive)
        observer.transitions.watch()
        # the lifecycle as a manager drives it: the nodes that answer the plant active, the
        # plant configured (activated by ~/start once its graph is connected)
        for node in plan.answering_nodes:
            bring_up(observer, plan.node_name(node), 'active', CONNECT_TIMEOUT, alive)
        bring_up(observer, plan.node_name(PLANT), 'inactive', CONNECT_TIMEOUT, alive)
        wait_until(lambda: not observer.missing_connections(include_start=False),
                   CONNECT_TIMEOUT, lambda: 'graph not connected after {:g} s; no publisher '
                   'for: {}'.format(CONNECT_TIMEOUT,
                                    ', '.join(observer.missing_connections(False))),
                   alive=alive)
        if recording.recorder is not None:
            with interrupts_held():
                recording.recorder.open_topics(
                    {s.topic: observer.resolved_topic(s.topic) for s in plan.streams})
        else:
            wait_until(lambda: _ros2_bag_subscribed(observer, plan.streams), CONNECT_TIMEOUT,
                       lambda: 'ros2 bag record did not subscribe to every topic', alive=alive)
        start_experiment(observer, CONNECT_TIMEOUT, START_SETTLE_TIME, alive=alive,
                         spinning=plan.spinning_before_start)
    except GraphTimeout as error:
        raise ExperimentError(str(error)) from None


def silence_limit(plan: RunPlan) -> float:
    """s of silence on a per-period stream after which the run is stopped: in real time
    REAL_TIME_SILENCE_LIMIT, in lock-step LOCK_STEP_SILENCE_FACTOR x lock_step_timeout (at
    least the real-time limit)."""
    if not plan.lock_step:
        return REAL_TIME_SILENCE_LIMIT
    timeout = plan.plant.lock_step_timeout
    return max(REAL_TIME_SILENCE_LIMIT, LOCK_STEP_SILENCE_FACTOR * timeout)


class Silence:
    """The per-period streams on which nothing has arrived for ``limit`` s of watching. A
    gap between two looks longer than SILENCE_LOOK_GAP (this process was stopped or starved:
    its recorder had no chance to take anything either) starts the watch again, so a
    recorder that resumes gets the whole limit to catch up."""

    def __init__(self, observer, streams, now: float,
                 limit: float = REAL_TIME_SILENCE_LIMIT) -> None:
        self.limit = limit
        self._observer = observer
        self._heard = {s.topic: (-1, now) for s in streams if s.per_period}
        self._looked = now

    def silent(self, now: float) -> list[str]:
        if now - self._looked > SILENCE_LOOK_GAP:
            self._heard = {topic: (count, now) for topic, (count, _) in self._heard.items()}
        self._looked = now
        found = []
        for topic, (count, since) in self._heard.items():
            received = self._observer.count(topic)
            if received != count:
                self._heard[topic] = (received, now)
            elif now - since > self.limit:
                found.append(topic)
        return found


def wait_for_completion(plan: RunPlan, recording: Recording, alive: Supervisor,
                        timeout: float, quiet: bool) -> float:
    """Show progress until the plant says the run is over (its latched ~/run_complete) and,
    in lock-step, every sample of every stream is in; the wall time it took, s."""
    from scara_smc.experiment.graph_calls import GraphTimeout, wait_until
    observer = recording.observer
    state_topic = plan.streams[0].topic
    started = time.monotonic()
    progress = Progress(plan.samples, plan.period, quiet)
    silence = Silence(observer, plan.streams, started, silence_limit(plan))

    def finished() -> bool:
        progress.show(observer.count(state_topic))
        done = observer.run_complete is not None and (
            not plan.lock_step or observer.samples_complete(plan.samples))
        if not done and (silent := silence.silent(time.monotonic())):
            mode = ('a lock-step run (twice lock_step_timeout: the plant is stalled too)'
                    if plan.lock_step else 'a real-time run')
            raise ExperimentError(
                f"nothing received on {', '.join(silent)} for {silence.limit:g} s of {mode} "
                f'({state_topic} at {observer.count(state_topic)} of {plan.samples} samples): '
                "the graph's writers no longer send to this process (was it stopped?); the "
                'run is stopped')
        return done

    try:
        wait_until(finished, timeout, lambda: f'not complete after {timeout:g} s: '
                   + ', '.join(f'{t} {n}' for t, n in observer.counts.items()),
                   poll=0.05, alive=alive)
    except GraphTimeout as error:
        raise ExperimentError(str(error)) from None
    finally:
        progress.close()
    wall = time.monotonic() - started
    if not plan.lock_step:
        time.sleep(SETTLE_TIME)  # let the last messages and diagnostics arrive
    return wall


def run(args, values, run_dir: Path, loop_ended: Callable[[], None] | None = None
        ) -> dict[str, Any]:
    """Run the graph, record the bag; return run facts (samples, wall time, exit codes).
    ``loop_ended`` is called once the loop is complete, before the nodes are stopped."""
    from scara_smc.names import CLOCK
    plan = RunPlan.of(args, values, run_dir)
    with Recording(plan) as recording:
        if not args.quiet:
            print(f'experiment: {len(plan.executables)} process(es) '
                  f"({'ros2 run' if plan.use_ros2 else 'installed executables'}), "
                  f'{plan.time_mode}, {plan.samples} samples; {discovery_settings()}; '
                  f'recording with the {plan.recorder_text}', file=sys.stderr, flush=True)
        if plan.external:  # before this run's own nodes: an external plant cannot start yet
            print(f"experiment: waiting for the external {', '.join(plan.external)}; "
                  'start each with: ros2 run scara_smc NODE (--ros-args --params-file '
                  f"{plan.run_dir / 'parameters.yaml'} for this run's values)",
                  file=sys.stderr, flush=True)
            await_external(plan, recording, recording.check, args.external_timeout)
        with GraphChildren(plan, recording) as children:
            alive = Supervisor(recording, children)
            connect_and_start(plan, recording, alive)
            if not args.quiet:
                print('experiment: started', file=sys.stderr, flush=True)
            wall = wait_for_completion(plan, recording, alive, args.timeout, args.quiet)
            children.all_answered = plan.lock_step  # (wait_for_completion checked them)
            if loop_ended is not None:
                loop_ended()
            plant_status = recording.observer.latest_status(PLANT_LOOP) or {}
            controller_status = recording.observer.latest_status(CONTROLLER_LOOP) or {}
            trajectory_status = recording.observer.latest_status(TRAJECTORY_SETPOINTS) or {}
            runaway = runaway_reports(plan.run_dir, recording.observer)
            outcomes = node_scheduling(recording)
            scheduling = record_scheduling(recording, outcomes)
            warn_scheduling(outcomes)
    # the bag is closed now, with everything that was still on its way
    finish_bag(plan, recording)
    published = recording.observer.published_counts()
    missing = missing_messages(recording, published)
    recorded = dict(recording.recorder.counts) if recording.recorder else None
    return {'samples': plan.samples, 'wall_time_s': wall, 'published_counts': published,
            'missing_messages': missing,
            'real_time_factor': (plan.samples - 1) * plan.period / wall,
            'exit_codes': children.codes, 'time_mode': plan.time_mode,
            'recorder': plan.recorder_text, 'recorded_counts': recorded,
            'plant_loop': status_values(plant_status),
            'controller_loop': status_values(controller_status),
            'trajectory_loop': status_values(trajectory_status), 'runaway': runaway,
            'scheduling': scheduling, 'clock_topic': plan.namespace + CLOCK,
            'namespace': plan.namespace or '/'}


def _ros2_bag_subscribed(observer, streams) -> bool:
    for stream in streams:
        infos = observer.get_subscriptions_info_by_topic(observer.resolved_topic(stream.topic))
        if not any(i.node_name.startswith('rosbag2_recorder') for i in infos):
            return False
    return True

