"""The plant's loop without ROS: the node graph's timing, driven as the plant node drives it."""
import pytest

from scara_smc.core.arithmetic import SCALAR
from scara_smc.params import build, parameters
from scara_smc.params.node_parameters import typed
from scara_smc.rt.plant_loop import Command, PlantLoop
from scara_smc.sim.closed_loop import ClosedLoop
from scara_smc.sim.simulate import simulate


def make_loop(lock_step: bool, **overrides) -> tuple[PlantLoop, dict]:
    values = parameters.graph_values(overrides={
        'time_mode': 'lock_step' if lock_step else 'real_time', **overrides})
    # the tests' deadlines are at made-up instants: a step takes no time on their clock
    return PlantLoop.of(typed('plant', values['plant']), clock_ns=lambda: 0), values


class NodeLoopPlant:
    """The plant node's loop as the closed loop's plant side, driven as the node drives it in
    lock-step: each reading published, a stale command refused, then the law's taken."""

    ops = SCALAR

    def __init__(self, loop: PlantLoop) -> None:
        self.loop, self.outcomes, self.positions, self.k = loop, [], [], 0

    @property
    def state(self):
        return self.loop.side.state

    def read(self):
        sample = self.loop.read_sample(self.k, now_s=0.0)
        self.positions.append(sample.position)
        return sample.position, sample.velocity

    def apply(self, torque):
        k, self.k = self.k, self.k + 1
        stale = self.loop.on_command((9.0, 9.0), self.loop.stamp_ns(k) + 1, now_s=0.0)
        assert stale is Command.STALE and self.loop.side.sample == k  # not sample k
        self.outcomes.append(self.loop.on_command(torque, self.loop.stamp_ns(k), now_s=0.0))
        return self.loop.side.applied


def test_lock_step_loop_driven_by_the_law_is_the_simulators_run():
    loop, values = make_loop(True)
    reference = simulate(values)
    plant = NodeLoopPlant(loop)
    ClosedLoop(loop.side.setup, build.law_of(values['controller']),
               values['controller']['control_law'], plant=plant).run()
    assert plant.outcomes == [Command.TAKEN] * loop.last_sample + [Command.LAST]
    assert loop.finished and plant.positions == [tuple(q) for q in reference.q_measured]
    assert loop.counters.stale_commands == loop.last_sample + 1
    assert loop.counters.commands == loop.last_sample + 1
    assert loop.on_command((1.0, 1.0), None, now_s=0.0) is Command.IGNORED


def test_real_time_loop_holds_torque_over_missed_periods_and_turns_it_off_without_commands():
    loop, values = make_loop(False)
    timeout = values['plant']['command_timeout_periods']
    period = loop.period_ns
    loop.start_deadlines(origin_stamp_ns=5_000_000_000)
    loop.read_sample(0, now_s=0.0)
    assert loop.on_command((1.0, -1.0), loop.stamp_ns(0), now_s=0.0) is Command.TAKEN
    assert loop.side.sample == 1  # integrated on arrival, ready for the deadline
    # the process woke three periods late: the arm ran on under the held torque
    assert loop.on_deadline(4 * period, late_ns=3 * period, index=4, missed=3) == 4
    assert loop.side.sample == 4 and loop.counters.missed_periods == 3
    assert loop.side.applied == (1.0, -1.0)
    loop.read_sample(4, now_s=0.0)
    for k in range(5, 5 + timeout):
        loop.on_deadline(k * period, late_ns=0, index=k, missed=0)
        loop.read_sample(k, now_s=0.0)
    assert loop.torque_off and loop.held_command == (0.0, 0.0)
    assert loop.counters.torque_off_events == 1
    newest = loop.stamp_ns(loop.sample)
    assert loop.on_command((0.5, 0.5), newest, now_s=0.0) is Command.TAKEN
    assert not loop.torque_off and loop.held_command == (0.5, 0.5)
    statistics = loop.statistics()
    assert statistics['missed_periods'] == 3 and statistics['torque_off_events'] == 1


def test_real_time_sample_0_is_the_first_deadline_and_the_command_timeout_counts_from_it():
    """Sample 0 comes start_lead_periods after the start; the periods before it have no
    sample a command could answer, so they are not periods without a command."""
    loop, values = make_loop(False)
    timeout = values['plant']['command_timeout_periods']
    period = loop.period_ns
    lead = 10 * timeout * period  # far longer than the timeout
    loop.start_deadlines(origin_stamp_ns=5_000_000_000)
    assert loop.stamp_ns(0) == 5_000_000_000
    assert loop.on_deadline(lead, late_ns=0, index=0, missed=0) == 0
    loop.read_sample(0, now_s=0.0)
    assert not loop.torque_off and loop.side.sample == 0
    for k in range(1, timeout + 2):
        assert loop.on_deadline(lead + k * period, late_ns=0, index=k, missed=0) == k
        loop.read_sample(k, now_s=0.0)
        assert loop.torque_off is (k > timeout), k  # the timeout's periods after sample 0
    assert loop.counters.torque_off_periods == 1 and loop.counters.missed_periods == 0
    # the interval between deadlines is measured from sample 0's, not from the start
    assert loop.statistics()['period_max_us'] <= period * 1e-3 + 5


def test_real_time_in_time_share_is_the_share_of_samples_answered_before_the_next_deadline():
    loop, _ = make_loop(False)
    period = loop.period_ns
    loop.start_deadlines(origin_stamp_ns=5_000_000_000)
    samples = 10
    for k in range(samples):  # samples 0 .. 9, each answered in its period but the last
        assert loop.on_deadline(k * period, late_ns=0, index=k, missed=0) == k
        loop.read_sample(k, now_s=0.0)
        if k < samples - 1:
            assert loop.on_command((1.0, 1.0), loop.stamp_ns(k), now_s=0.0) is Command.TAKEN
    assert loop.statistics()['in_time_share'] == (samples - 1) / samples


class StepTimedClock:
    """CLOCK_MONOTONIC as a loop sees it when each of its integration steps takes
    ``step_ns``: the last deadline's wake-up plus the steps since."""

    def __init__(self, step_ns: int) -> None:
        self.step_ns, self.woken_ns, self.loop, self.sample_at_wake = step_ns, 0, None, 0

    def wake(self, loop, now_ns: int) -> None:
        self.loop, self.woken_ns, self.sample_at_wake = loop, now_ns, loop.side.sample

    def __call__(self) -> int:
        return self.woken_ns + self.step_ns * (self.loop.side.sample - self.sample_at_wake)


@pytest.mark.parametrize('step_ns, per_period', [
    (25_000, 4),  # 0.1 of a 1 ms period is 4 steps of 25 us
    (1_000_000, 2),  # a step slower than the share: still one of the backlog besides its own
])
def test_after_a_stall_the_real_time_loop_works_off_the_backlog_a_share_of_each_period(
        step_ns, per_period):
    overrides = {'command_timeout_periods': 100000, 'catch_up_share': 0.1}  # torque held
    values = parameters.graph_values(overrides={'time_mode': 'real_time', **overrides})
    clock = StepTimedClock(step_ns)
    bounded = PlantLoop.of(typed('plant', values['plant']), clock_ns=clock)
    at_once = PlantLoop.of(
        # steps take no time
        typed('plant', dict(values['plant'], catch_up_share=1.0)), clock_ns=lambda: 0)
    period = bounded.period_ns
    for loop in (bounded, at_once):
        loop.start_deadlines(origin_stamp_ns=5_000_000_000)
        loop.read_sample(0, now_s=0.0)
        assert loop.on_command((2.0, -1.0), loop.stamp_ns(0), now_s=0.0) is Command.TAKEN

    def deadline(loop, k, missed=0):
        clock.wake(loop, k * period)  # woken at the deadline
        return loop.on_deadline(k * period, late_ns=missed * period, index=k, missed=missed)

    # 100 periods stalled: the arm is integrated to the clock in one go when steps take no
    # time; else a share of each period at a time, the published samples lagging the clock
    assert deadline(at_once, 100, missed=99) == 100
    read = [deadline(bounded, 100, missed=99)]
    k = 100
    while read[-1] != k:
        bounded.read_sample(read[-1], now_s=0.0)
        at_once.read_sample(k, now_s=0.0)
        k += 1
        read.append(deadline(bounded, k))
        deadline(at_once, k)
    # each period integrates per_period periods: its own and per_period - 1 of the backlog
    assert read[0] == 1 + per_period
    assert all(b - a == per_period for a, b in zip(read[:-2], read[1:-1]))
    assert len(read) - 1 <= (100 - read[0]) / (per_period - 1) + 1  # the backlog shrank
    assert bounded.counters.catch_up_periods == len(read) - 1
    assert bounded.counters.missed_periods == at_once.counters.missed_periods == 99
    assert at_once.counters.catch_up_periods == 0
    # nothing skipped: the same periods under the same torque, the same arm
    assert bounded.side.sample == at_once.side.sample == k
    assert tuple(bounded.side.state.q) == tuple(at_once.side.state.q)
    assert tuple(bounded.side.state.qd) == tuple(at_once.side.state.qd)


def test_a_catch_up_still_lagging_as_the_schedule_ends_counts_every_sample_once():
    """Every sample is published or counted missed, also when a stall's backlog is still
    being worked off as the clock passes the run's last deadline."""
    values = parameters.graph_values(overrides={
        'time_mode': 'real_time', 'command_timeout_periods': 100000, 'catch_up_share': 0.1})
    clock = StepTimedClock(25_000)  # 4 steps a period: 3 of the backlog
    loop = PlantLoop.of(typed('plant', values['plant']), clock_ns=clock)
    period, last = loop.period_ns, loop.last_sample
    loop.start_deadlines(origin_stamp_ns=5_000_000_000)
    published = []

    def deadline(k, missed=0):
        clock.wake(loop, k * period)
        sample = loop.on_deadline(k * period, late_ns=missed * period, index=k, missed=missed)
        if sample is not None:
            loop.read_sample(sample, now_s=0.0)
            published.append(sample)
        return sample

    for k in range(last - 30):
        deadline(k)
    k = last + 50  # stalled past the end of the schedule
    deadline(k, missed=k - (last - 30))
    while deadline(k := k + 1) is not None:
        assert k < last + 1000
    assert published == sorted(set(published)) and published[-1] == last
    assert len(published) + loop.counters.missed_periods == last + 1
    assert loop.counters.catch_up_periods > 1  # the backlog outlived the schedule


def test_real_time_loop_refuses_a_command_for_a_sample_not_yet_published():
    loop, _ = make_loop(False)
    loop.start_deadlines(origin_stamp_ns=5_000_000_000)
    loop.read_sample(10, now_s=0.0)
    forged = loop.stamp_ns(10) + 10 ** 12  # far in the future
    assert loop.on_command((1.0, 1.0), forged, now_s=0.0) is Command.FUTURE
    assert loop.counters.future_commands == 1 and loop.held_command == (0.0, 0.0)
    # not made to look stale by the forgery
    assert loop.on_command((2.0, 2.0), loop.stamp_ns(10), now_s=0.0) is Command.TAKEN
    assert loop.held_command == (2.0, 2.0) and loop.counters.stale_commands == 0
    loop.read_sample(11, now_s=0.0)
    between = loop.stamp_ns(11) - 1  # after the newest answered, but no sample's stamp
    assert loop.on_command((4.0, 4.0), between, now_s=0.0) is Command.FUTURE
    assert loop.held_command == (2.0, 2.0) and loop.counters.future_commands == 2


@pytest.mark.parametrize('lock_step', [True, False])
def test_an_answer_to_a_sample_already_answered_is_a_repeat_and_not_taken(lock_step):
    loop, _ = make_loop(lock_step)
    loop.start_deadlines(origin_stamp_ns=5_000_000_000)
    for k in range(3):
        loop.read_sample(k, now_s=0.0)
        assert loop.on_command((1.0, 1.0), loop.stamp_ns(k), now_s=0.0) is Command.TAKEN
    state = loop.side.state
    for k in (2, 0):  # the newest sample answered, an older one
        assert loop.on_command((9.0, 9.0), loop.stamp_ns(k), now_s=0.0) is Command.REPEATED
    assert loop.counters.repeated_answers == 2 and loop.counters.commands == 3
    assert loop.side.state == state and loop.held_command != (9.0, 9.0)


@pytest.mark.parametrize('lock_step', [True, False])
def test_refused_commands_are_ignored_and_real_time_goes_to_safe_torque_off(lock_step):
    loop, _ = make_loop(lock_step)
    loop.read_sample(0, now_s=0.0)
    loop.refuse_commands()
    assert loop.on_command((1.0, 1.0), loop.stamp_ns(0), now_s=0.0) is Command.IGNORED
    assert loop.counters.ignored_commands == 1 and loop.side.sample == 0
    assert loop.torque_off is (not lock_step)
