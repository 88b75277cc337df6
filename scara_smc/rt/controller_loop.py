"""The controller's loop without ROS: which joint state is answered, with which setpoint,
which waits, which is refused, and when the run is complete. The controller node turns its
messages into these calls and publishes what they answer (nodes/controller_node.py).

Lock-step: the plant publishes sample k + 1 only once sample k is answered, so a state is
answered with the setpoint of exactly its stamp, and waits for it when it has not come yet
(one state at a time). A state stamped later than the sample after the last one answered
was answered by another node (BEYOND_NEXT: a second commander of the plant).

Real time: a state is answered at once with the setpoint interpolated at its stamp (held at
the buffered span's ends), and T of eq. (59) is the time since the previous state answered.
A state stamped beyond the wall clock plus state_timeout is refused (AHEAD).

Either way, a state stamped at or before the last one answered is never answered: REPEATED
(the same stamp: a second plant) or OLDER (rejected, or a second plant when the graph shows
one: the node decides). The run is complete once the state stamped run_length after the
first setpoint is answered.
"""
from __future__ import annotations

import dataclasses
import enum
import math
import time
from typing import Callable, NamedTuple

from scara_smc.core.arm import Vec2
from scara_smc.core.laws import Controller, ControlOutput
from scara_smc.core.setpoints import Setpoint, SetpointBuffer


@dataclasses.dataclass
class ControllerCounters:
    """What the controller counted (published on /diagnostics as they are named here)."""

    samples: int = 0  # joint states answered with a command
    rejected_states: int = 0  # unreadable, older than the last answered, or ahead of time
    waited_for_setpoint: int = 0  # lock-step: states kept until their setpoint came
    held_setpoints: int = 0  # real time: answered with a setpoint held at the span's end
    no_setpoint: int = 0  # real time: states before any setpoint (not answered)
    gain_changes: int = 0
    stale_events: int = 0  # real time: joint states stopped for state_timeout
    rejected_setpoints: int = 0
    states_after_run: int = 0  # the plant's final state, held after the run
    intruder_events: int = 0
    ignored_states: int = 0  # states while inputs are not trusted (intruder, runaway)
    inactive_states: int = 0  # states while deactivated

    def as_dict(self) -> dict[str, int]:
        return dataclasses.asdict(self)


class Verdict(enum.Enum):
    """What became of a joint state."""

    ANSWERED = 'answered'  # the law ran: StateOutcome.answer holds the command
    WAITING = 'waiting for its setpoint'  # lock-step: answered when the setpoint comes
    NO_SETPOINT = 'no setpoint yet'  # real time: nothing to interpolate; not answered
    AFTER_RUN = 'after the run'  # the run is complete: not answered
    REPEATED = 'stamped as the last one answered'
    OLDER = 'stamped before the last one answered'
    BEYOND_NEXT = 'beyond the sample after the last one answered'  # lock-step
    AHEAD = 'ahead of the schedule'  # real time: beyond the wall clock + state_timeout


class Answer(NamedTuple):
    """The law's answer to the joint state stamped ``stamp_ns``: ``output`` (its torque is
    the command); ``periods``: periods since the previous state answered (1 in lock-step);
    ``evaluate``: this sample's F, sigma and e are published (every
    evaluation_period_samples); ``completes``: it is the run's last sample. (Named tuples,
    as StateOutcome: one of each per sample answered, a third of a frozen dataclass's cost.)"""

    stamp_ns: int
    output: ControlOutput
    periods: int
    evaluate: bool
    completes: bool


class StateOutcome(NamedTuple):
    verdict: Verdict
    stamp_ns: int
    answer: Answer | None = None
    detail: str = ''  # why, for a refusal: a line naming the stamps


class ControllerLoop:
    """The sequencing of one controller's samples (see the module docstring).

    law: the law with its state (core.laws.Controller). period_ns: T. run_length_ns: from
    the first setpoint's stamp to the last sample's. evaluation_every: samples between
    publications of F, sigma and e. state_timeout_s: real time, how long joint states may
    stop before the input is stale, and how far ahead of the wall clock a stamp may be.
    wall_clock_ns: the machine's clock (the plant's stamps are this machine's time).
    """

    def __init__(self, law: Controller, period_ns: int, run_length_ns: int, lock_step: bool,
                 evaluation_every: int, state_timeout_s: float,
                 wall_clock_ns: Callable[[], int] = time.time_ns) -> None:
        self.law = law
        self.period_ns = period_ns
        self.run_length_ns = run_length_ns
        self.lock_step = lock_step
        self.evaluation_every = evaluation_every
        self.state_timeout_s = state_timeout_s
        self._wall_clock_ns = wall_clock_ns
        self.counters = ControllerCounters()
        self.setpoints = SetpointBuffer()
        self.pending: tuple[int, Vec2, Vec2] | None = None  # lock-step: waiting state
        self.previous_stamp: int | None = None  # the last state answered, ns
        self.final_stamp: int | None = None  # the run's last sample, ns (first setpoint on)
        self.complete = False
        self.error_max = 0.0  # largest |e| answered so far, m
        self.stale = False
        self.last_state_at: float | None = None  # s, monotonic: the last state that came

    # --- inputs -------------------------------------------------------------------------

    def on_setpoint(self, add: Callable[[SetpointBuffer, int, Vec2], None], stamp_ns: int,
                    value: Vec2) -> StateOutcome | None:
        """A checked setpoint (``add``: SetpointBuffer.add_position or .add_velocity); the
        waiting state's outcome when this completes its setpoint (lock-step)."""
        if self.final_stamp is None:
            self.final_stamp = stamp_ns + self.run_length_ns
        add(self.setpoints, stamp_ns, value)
        if self.pending is None:
            return None
        stamp, q, qd = self.pending
        setpoint = self.setpoints.exact(stamp)
        if setpoint is None:
            return None
        self.pending = None
        return self._control(stamp, q, qd, setpoint)

    def arrived(self, now_s: float) -> bool:
        """A joint state came at ``now_s`` (monotonic, s); True when the input was stale
        until now (it is fresh again). After the run nothing is watched."""
        if self.complete:
            return False
        self.last_state_at = now_s
        was_stale, self.stale = self.stale, False
        return was_stale

    def went_stale(self, now_s: float) -> bool:
        """Real time, looked at now and then: True once when joint states have stopped for
        state_timeout (counted in stale_events); never after the run."""
        if self.last_state_at is None or self.complete or self.stale:
            return False
        if now_s - self.last_state_at <= self.state_timeout_s:
            return False
        self.stale = True
        self.counters.stale_events += 1
        return True

    def on_state(self, stamp_ns: int, q: Vec2, qd: Vec2) -> StateOutcome:
        """A readable joint state (angles rad, velocities rad/s, in joint_names order):
        answered, kept, or refused (its Verdict; the node counts and names the refusals,
        which may need the graph). LawFailure when the law fails on it."""
        if self.complete:
            self.counters.states_after_run += 1
            return StateOutcome(Verdict.AFTER_RUN, stamp_ns)
        if self.lock_step:
            if stamp_ns > self.latest_plausible_stamp():  # another node answered the plant
                return StateOutcome(Verdict.BEYOND_NEXT, stamp_ns)
            refused = self._answered_already(stamp_ns)
            if refused is not None:  # never kept in place of the next sample
                return refused
            setpoint = self.setpoints.exact(stamp_ns)
            if setpoint is None:
                self.counters.waited_for_setpoint += 1
                self.pending = (stamp_ns, q, qd)
                return StateOutcome(Verdict.WAITING, stamp_ns)
        else:
            setpoint = self.setpoints.interpolated(stamp_ns)
            if setpoint is None:
                self.counters.no_setpoint += 1
                return StateOutcome(Verdict.NO_SETPOINT, stamp_ns)
            if setpoint.held:
                self.counters.held_setpoints += 1
        return self._control(stamp_ns, q, qd, setpoint)

    # --- the law ------------------------------------------------------------------------

    def latest_plausible_stamp(self) -> int:
        """The newest stamp a joint state may have, ns: lock-step, the sample after the last
        one answered (the plant publishes one sample at a time); real time, the wall clock
        plus state_timeout (the plant's clock is this machine's)."""
        if self.lock_step:
            return (self.period_ns if self.previous_stamp is None
                    else self.previous_stamp + self.period_ns)
        return self._wall_clock_ns() + round(self.state_timeout_s * 1e9)

    def _answered_already(self, stamp_ns: int) -> StateOutcome | None:
        """REPEATED or OLDER for a state stamped at or before the last one answered (not
        counted here: the node decides whether it is a second plant's), else None."""
        previous = self.previous_stamp
        if previous is None or stamp_ns > previous:
            return None
        if stamp_ns == previous:
            return StateOutcome(Verdict.REPEATED, stamp_ns,
                                detail=f'two joint states stamped {stamp_ns} ns')
        return StateOutcome(Verdict.OLDER, stamp_ns,
                            detail=f"stamp {stamp_ns} ns is not after the last state's "
                                   f'{previous} ns')

    def _control(self, stamp_ns: int, q: Vec2, qd: Vec2, setpoint: Setpoint) -> StateOutcome:
        refused = self._answered_already(stamp_ns)
        if refused is not None:
            return refused
        latest = self.latest_plausible_stamp()
        if stamp_ns > latest:
            return StateOutcome(Verdict.AHEAD, stamp_ns,
                                detail=f'stamp {stamp_ns} ns is ahead of the schedule (at most '
                                       f'{latest} ns)')
        elapsed = None  # lock-step: exactly the period
        if not self.lock_step and self.previous_stamp is not None:
            elapsed = (stamp_ns - self.previous_stamp) * 1e-9
        self.previous_stamp = stamp_ns
        output = self.law.update(q, qd, setpoint.position, setpoint.velocity, elapsed)
        evaluate = self.counters.samples % self.evaluation_every == 0
        self.setpoints.discard_before(stamp_ns)
        self.error_max = max(self.error_max, math.hypot(*output.error))
        self.counters.samples += 1
        completes = self.final_stamp is not None and stamp_ns >= self.final_stamp
        if completes:
            self.complete = True
            self.stale = False
        periods = 1 if elapsed is None else max(round(elapsed * 1e9 / self.period_ns), 1)
        return StateOutcome(Verdict.ANSWERED, stamp_ns,
                            Answer(stamp_ns, output, periods, evaluate, completes))
