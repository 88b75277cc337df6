"""The plant's loop without ROS: which command drives the arm, when the arm is integrated,
safe torque off, and the loop's counters and timing.

The plant node is a shell around a ``PlantLoop``: it turns messages into calls and
publishes what the calls return. Times are passed in (monotonic seconds and nanoseconds),
so a test drives the loop as the node does, without a clock or a graph.

Lock-step: ``read_sample(k)`` gives sample k; the command stamped k is integrated over
[kT, (k+1)T] (``on_command`` returns TAKEN) and the node publishes sample k + 1; the one
that answers the last sample ends the run (LAST). A command for another sample is stale.

Either mode: one writer delivers in order and the controller answers each sample once, so a
command that answers a sample already answered (REPEATED) comes from a second commander.

Real time: sample 0's stamp is set ahead of it (``start_deadlines``, announced by the node)
and its deadline is the first ``on_deadline``. The newest command is held until the next
one, even when it answers an older sample than the last published (LATE: late, but the
freshest torque); one whose stamp is no published sample's (later than the newest, or
between two samples' stamps) is refused (FUTURE). The command answering the newest sample
is integrated at once, so that at the next deadline the plant only reads the encoders.
``on_deadline`` integrates whatever the commands did not, under the held torque, over every
period that passed (the real arm does not wait), for at most ``catch_up_share`` of each
period (after a stall the samples lag the clock until the backlog is worked off, so no
period holds the CPU for long), and returns the sample to publish (the latest deadline
passed, or where the arm is while catching up: missed_periods counts the gaps). No command for
``command_timeout_periods`` of the plant's own periods is safe torque off (zero torque)
until commands come back.
"""
from __future__ import annotations

import dataclasses
import enum
import time
from typing import Callable

from scara_smc.core.arm import Vec2
from scara_smc.params import build
from scara_smc.params.node_parameters import PlantNodeParameters
from scara_smc.rt.loop_statistics import CpuPerPeriod, Histogram
from scara_smc.rt.realtime import catch_up_spent, period_ns
from scara_smc.sim.closed_loop import PlantSide

# loop counters that count deadlines: real_time only
DEADLINE_COUNTS = ('late_periods', 'missed_periods', 'catch_up_periods', 'answered_in_time',
                   'late_commands')


@dataclasses.dataclass
class LoopCounters:
    """What the loop counted (published on /diagnostics as they are named here)."""

    commands: int = 0  # commands taken (held or integrated)
    rejected_commands: int = 0  # unreadable, or answering no published sample (FUTURE)
    stale_commands: int = 0  # lock-step: not the awaited sample
    repeated_answers: int = 0  # answered a sample already answered: a second commander
    saturated_samples: int = 0  # periods whose torque the amplifiers saturated
    late_periods: int = 0  # deadlines woken later than late_period_tolerance
    missed_periods: int = 0  # deadlines passed without a sample of their own
    catch_up_periods: int = 0  # periods whose sample lagged the clock (catch_up_share)
    answered_in_time: int = 0  # samples answered before the next deadline
    late_commands: int = 0  # commands held that answered an older sample
    torque_off_periods: int = 0
    torque_off_events: int = 0
    intruder_events: int = 0
    ignored_commands: int = 0  # commands while they are refused (intruder, runaway)
    future_commands: int = 0
    runaway_events: int = 0


class Command(enum.Enum):
    """What became of a command (``PlantLoop.on_command``)."""

    IGNORED = 'ignored'  # before the first sample, after the run, or commands refused
    STALE = 'stale'
    REPEATED = 'repeated'  # answers a sample already answered: another commander
    FUTURE = 'future'  # answers no published sample (not yet, or no sample's stamp)
    LATE = 'late'  # real time: held, though it answers an older sample
    TAKEN = 'taken'  # answered the awaited sample
    LAST = 'last'  # lock-step: answered the last sample, the run is complete


@dataclasses.dataclass(frozen=True)
class Sample:
    """One sample read from the encoders: ``ordinal`` counts the samples read before it."""

    index: int
    ordinal: int
    position: Vec2
    velocity: Vec2
    effort: Vec2


class PlantLoop:
    """The arm's loop, period by period, for the plant node (see the module docstring).

    period_ns: T. last_sample: index of the run's last sample. late_tolerance_ns: a
    deadline woken later than this counts as a late period.
    """

    def __init__(self, plant_side: PlantSide, period_ns: int, last_sample: int,
                 lock_step: bool, command_timeout_periods: int, late_tolerance_ns: int,
                 catch_up_ns: int | None = None,
                 clock_ns: Callable[[], int] = time.monotonic_ns) -> None:
        self.side = plant_side
        self.period_ns = period_ns
        self.last_sample = last_sample
        self.lock_step = lock_step
        self.command_timeout_periods = command_timeout_periods
        self.late_tolerance_ns = late_tolerance_ns
        self.catch_up_ns = catch_up_ns  # real time: per period, for a backlog (None: no bound)
        self._clock_ns = clock_ns
        self.counters = LoopCounters()
        self.sample = -1  # index of the last sample read; -1 before the start
        self.read_count = 0
        self.origin_ns = 0  # real time: stamp of sample 0, ns
        self.awaiting_stamp: int | None = None  # the sample a command should answer, ns
        self.published_at = 0.0  # monotonic s of the last sample
        self.held_command: Vec2 = (0.0, 0.0)
        self.held_stamp = -1  # the stamp of the newest command taken, ns
        self.torque_off = False
        self.commands_refused = False
        self.finished = False
        # lock-step: commands for other samples since the last one read, and the newest
        self.out_of_step: tuple[int, int | None] = (0, None)
        # counted in the plant's own periods, not in wall time: a stall of the whole process
        # (the host descheduling it) delays plant and controller alike and is no fault of
        # the controller's; a controller that is gone lets the plant's periods run on
        self._periods_without_command = 0
        self._last_deadline_ns: int | None = None
        # state-to-command latency, interval between samples and lateness of each wake-up
        # against its deadline, us: fixed bins, O(1) per sample
        self.latencies = Histogram()
        self.intervals = Histogram()
        self.wake_late = Histogram()
        self.cpu = CpuPerPeriod()

    @classmethod
    def of(cls, params: PlantNodeParameters,
           clock_ns: Callable[[], int] = time.monotonic_ns) -> PlantLoop:
        """The loop of a plant's parameters: the arm, its amplifiers and its encoders as
        simulate and the sweep run them (build.experiment_setup), at time_mode;
        ``clock_ns``: the monotonic clock a period's catching up is timed on."""
        setup = build.experiment_setup(params)
        period = period_ns(setup.period)
        return cls(PlantSide(setup), period, setup.samples - 1,
                   params.time_mode == 'lock_step', params.command_timeout_periods,
                   round(params.late_period_tolerance * period),
                   round(params.catch_up_share * period), clock_ns)

    def lock_step_stall(self, now_s: float, timeout_s: float, command_topic: str
                        ) -> str | None:
        """lock_step: why the run stops, once the awaited command has not come for
        ``timeout_s`` (lock_step_timeout) since the sample was read at ``published_at``
        (``now_s``, monotonic); None while it may still come."""
        if self.finished or self.sample < 0 or self.awaiting_stamp is None:
            return None
        if now_s - self.published_at <= timeout_s:
            return None
        t = self.sample * self.side.setup.period
        count, newest = self.out_of_step
        if count:
            cause = (f'{count} command(s) for other samples arrived meanwhile (the newest '
                     f'for t = {(newest or 0) * 1e-9:.3f} s): plant and controller are out '
                     'of step (a restarted node, or forged joint states or commands)')
        else:
            cause = f'is the controller running and publishing on {command_topic}?'
        return (f'no command for sample {self.sample} (t = {t:.3f} s) within '
                f'lock_step_timeout = {timeout_s:g} s: {cause}')

    # --- samples ----------------------------------------------------------------------

    def stamp_ns(self, index: int) -> int:
        """The stamp of sample ``index``: k T in lock-step, origin + k T in real time."""
        return (0 if self.lock_step else self.origin_ns) + index * self.period_ns

    def read_sample(self, index: int, now_s: float) -> Sample:
        """Read the encoders at the state of sample ``index`` (at ``now_s``, monotonic)."""
        elapsed = (index - self.sample) * self.side.setup.period if self.sample >= 0 else None
        self.sample = index
        position, velocity = self.side.read(elapsed)
        self.awaiting_stamp = self.stamp_ns(index)
        self.out_of_step = (0, None)
        self.published_at = now_s
        reading = Sample(index, self.read_count, position, velocity, self.side.applied)
        self.read_count += 1
        return reading

    def finish(self) -> None:
        self.finished = True
        self.awaiting_stamp = None

    def _advance(self, torque: Vec2) -> None:
        """Integrate one period under ``torque`` held, counting a saturated one."""
        if self.side.advance(torque) != tuple(torque):
            self.counters.saturated_samples += 1

    # --- commands ---------------------------------------------------------------------

    def on_command(self, torque: Vec2, stamp: int | None, now_s: float) -> Command:
        """A command answering the sample stamped ``stamp`` (ns; None: the latest sample)."""
        counters = self.counters
        if self.finished or self.sample < 0:
            return Command.IGNORED
        if self.commands_refused:
            counters.ignored_commands += 1
            return Command.IGNORED
        if stamp is not None and stamp <= self.held_stamp:
            counters.repeated_answers += 1
            return Command.REPEATED
        if self.lock_step:
            if self.awaiting_stamp is None or (stamp is not None
                                               and stamp != self.awaiting_stamp):
                counters.stale_commands += 1
                self.out_of_step = (self.out_of_step[0] + 1, stamp)
                return Command.STALE
            counters.commands += 1
            self.latencies.record((now_s - self.published_at) * 1e6)
            self.held_stamp = self.awaiting_stamp
            if self.sample == self.last_sample:
                self.finish()
                return Command.LAST
            self._advance(torque)
            self.awaiting_stamp = None
            return Command.TAKEN
        if stamp is not None and (stamp > self.stamp_ns(self.sample)
                                  or (stamp - self.origin_ns) % self.period_ns):
            counters.future_commands += 1
            counters.rejected_commands += 1
            return Command.FUTURE
        counters.commands += 1
        self.held_command = (torque[0], torque[1])
        self._periods_without_command = 0
        self.torque_off = False
        self.held_stamp = stamp if stamp is not None else self.held_stamp
        if not (stamp is None or stamp == self.awaiting_stamp):
            counters.late_commands += 1
            return Command.LATE
        self.awaiting_stamp = None  # one answer per sample
        self.latencies.record((now_s - self.published_at) * 1e6)
        counters.answered_in_time += 1
        if self.side.sample == self.sample:  # the next state, ready for the deadline
            self._advance(self.held_command)
        return Command.TAKEN

    def reject(self) -> None:
        """A command that could not be read (counted)."""
        self.counters.rejected_commands += 1

    # --- real time --------------------------------------------------------------------

    def on_deadline(self, now_ns: int, late_ns: int, index: int, missed: int) -> int | None:
        """The deadline of sample ``index`` (``missed`` passed before it without one), woken
        ``late_ns`` after it at ``now_ns`` (monotonic): the sample to read, or None when the
        run is complete (the last sample was read)."""
        counters = self.counters
        if self.sample == self.last_sample:
            self.finish()
            return None
        if index > self.last_sample:  # the gap runs past the end: only the run's periods
            missed = max(missed - (index - self.last_sample), 0)
            index = self.last_sample
        self.cpu.mark(missed + 1)
        self.wake_late.record(late_ns * 1e-3)
        if late_ns > self.late_tolerance_ns:
            counters.late_periods += 1
        if self.sample >= 0:  # from sample 0 on: before it there was nothing to answer
            self._periods_without_command += 1
        if self._periods_without_command > self.command_timeout_periods:
            self.safe_torque_off()
        if self.torque_off:
            counters.torque_off_periods += 1
        # the periods not integrated yet (on the command's arrival, or missed), for at most
        # catch_up_ns of this period: a stall's backlog is worked off over the next periods,
        # the samples lagging the clock meanwhile
        steps = 0
        while self.side.sample < index:
            self._advance(self.held_command)
            steps += 1
            if self.side.sample < index and catch_up_spent(steps, 1, now_ns, self.catch_up_ns,
                                                           self._clock_ns):
                counters.catch_up_periods += 1
                index = self.side.sample  # this period reads where the arm is
                break
        # the samples between the last one read and this one are never published (the arm
        # was integrated over them): counted from the samples, so that published + missed is
        # the run's samples also when a catch-up still lags as the schedule ends
        counters.missed_periods += max(index - self.sample - 1, 0)
        if self._last_deadline_ns is not None:
            self.intervals.record((now_ns - self._last_deadline_ns) * 1e-3)
        self._last_deadline_ns = now_ns
        return index

    def start_deadlines(self, origin_stamp_ns: int) -> None:
        """Real time: sample 0 is stamped ``origin_stamp_ns``; its deadline is the first
        ``on_deadline`` (the interval between deadlines is measured from there)."""
        self.origin_ns = origin_stamp_ns
        self._last_deadline_ns = None

    def safe_torque_off(self) -> None:
        """Zero torque from now on, until a command comes (one event per stretch)."""
        self.held_command = (0.0, 0.0)
        if not self.torque_off:
            self.torque_off = True
            self.counters.torque_off_events += 1

    def refuse_commands(self) -> None:
        """From now on every command is ignored (an intruder, or this process lost its real
        time); in real time the arm goes to safe torque off for the rest of the run."""
        self.commands_refused = True
        if not self.lock_step:
            self.safe_torque_off()

    # --- figures ----------------------------------------------------------------------

    def statistics(self) -> dict:
        """Counters and timing of the loop so far (published on /diagnostics).

        Percentiles are upper bin edges of 5 us bins (loop_statistics.Histogram). in_time_share:
        commands that answered the latest sample before the next deadline, per period
        (missed periods count as not in time).
        """
        # the counters are flat ints: vars() is their dict (asdict's deep copy cost more)
        values = dict(vars(self.counters), sample=self.sample,
                      last_sample=self.last_sample, published=self.read_count,
                      finished=self.finished)
        if self.lock_step:  # counts of deadlines, which a lock-step run does not have
            for name in DEADLINE_COUNTS:
                del values[name]
        if self.latencies.count:
            lat = self.latencies
            values.update(latency_p50_us=lat.percentile(50), latency_p99_us=lat.percentile(99),
                          latency_p999_us=lat.percentile(99.9), latency_max_us=lat.maximum)
        if self.intervals.count:
            iv, wake = self.intervals, self.wake_late
            values.update(period_mean_us=iv.mean, period_std_us=iv.std,
                          period_max_us=iv.maximum, wake_late_p99_us=wake.percentile(99),
                          wake_late_max_us=wake.maximum)
            # samples 0 .. sample
            values['in_time_share'] = self.counters.answered_in_time / max(self.sample + 1, 1)
        values.update(self.cpu.figures())
        return values
