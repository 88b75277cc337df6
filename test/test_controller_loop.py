"""The controller's loop without ROS: the node's sequencing of samples, driven as the
controller node drives it (rt/controller_loop.py)."""
import pytest

from scara_smc.core.setpoints import SetpointBuffer
from scara_smc.params import build, parameters
from scara_smc.params.node_parameters import typed
from scara_smc.rt.controller_loop import ControllerLoop, Verdict
from scara_smc.rt.realtime import period_ns
from scara_smc.sim.closed_loop import PlantSide
from scara_smc.sim.simulate import simulate

PERIOD_NS = 1_000_000


def make_loop(lock_step: bool, wall_clock_ns=lambda: 0, **overrides):
    values = parameters.graph_values(overrides={
        'time_mode': 'lock_step' if lock_step else 'real_time', **overrides})
    controller = values['controller']
    params = typed('controller', controller)
    period = period_ns(controller['period'])
    samples = build.sample_count(controller['period'], build.path(params.path).duration)
    loop = ControllerLoop(build.controller_of(controller), period, samples * period, lock_step,
                          build.evaluation_every(params),
                          controller['state_timeout_periods'] * controller['period'],
                          wall_clock_ns)
    return loop, values


def give_setpoint(loop, path, k):
    """Sample k's setpoint as the trajectory sends it: the pose, then the twist."""
    setpoint = path.sample(k * path_period(loop))
    loop.on_setpoint(SetpointBuffer.add_position, k * loop.period_ns, setpoint.position)
    return loop.on_setpoint(SetpointBuffer.add_velocity, k * loop.period_ns, setpoint.velocity)


def path_period(loop):
    return loop.period_ns * 1e-9


def test_lock_step_loop_answering_the_plant_side_is_the_simulators_run():
    loop, values = make_loop(True, **{'path.hold_duration': 0.1})
    reference = simulate(values)
    setup = build.experiment_setup(typed('plant', values['plant']))
    plant, torques, evaluated = PlantSide(setup), [], []
    for k in range(setup.samples):
        assert give_setpoint(loop, setup.path, k) is None  # no state waits for it
        q, qd = plant.read()
        outcome = loop.on_state(k * loop.period_ns, q, qd)
        assert outcome.verdict is Verdict.ANSWERED and outcome.answer.periods == 1
        torques.append(outcome.answer.output.torque)
        evaluated.append(outcome.answer.evaluate)
        plant.apply(outcome.answer.output.torque)
    assert torques == [tuple(t) for t in reference.torque]
    assert outcome.answer.completes and loop.complete
    assert loop.counters.samples == setup.samples and loop.counters.waited_for_setpoint == 0
    every = build.evaluation_every(typed('controller', values['controller']))
    assert evaluated == [k % every == 0 for k in range(setup.samples)]
    after = loop.on_state((setup.samples + 1) * loop.period_ns, q, qd)
    assert after.verdict is Verdict.AFTER_RUN and loop.counters.states_after_run == 1


def test_lock_step_a_state_before_its_setpoint_waits_and_is_answered_when_it_comes():
    loop, values = make_loop(True)
    path = build.path(typed('trajectory', values['trajectory']).path)
    q, qd = (1.7, 1.6), (0.0, 0.0)
    give_setpoint(loop, path, 0)
    assert loop.on_state(0, q, qd).verdict is Verdict.ANSWERED
    assert loop.on_state(PERIOD_NS, q, qd).verdict is Verdict.WAITING
    assert loop.counters.waited_for_setpoint == 1 and loop.counters.samples == 1
    # a state of a sample already answered never takes the waiting one's place
    assert loop.on_state(0, q, qd).verdict is Verdict.REPEATED
    served = give_setpoint(loop, path, 1)
    assert served.verdict is Verdict.ANSWERED and served.stamp_ns == PERIOD_NS
    assert loop.previous_stamp == PERIOD_NS and loop.pending is None


@pytest.mark.parametrize('lock_step', [True, False])
def test_states_stamped_at_or_before_the_last_answered_are_not_answered(lock_step):
    loop, values = make_loop(lock_step, wall_clock_ns=lambda: 10 * PERIOD_NS)
    path = build.path(typed('trajectory', values['trajectory']).path)
    q, qd = (1.7, 1.6), (0.0, 0.0)
    for k in range(3):
        give_setpoint(loop, path, k)
    assert loop.on_state(PERIOD_NS, q, qd).verdict is Verdict.ANSWERED
    repeated, older = loop.on_state(PERIOD_NS, q, qd), loop.on_state(0, q, qd)
    assert (repeated.verdict, older.verdict) == (Verdict.REPEATED, Verdict.OLDER)
    assert f'{PERIOD_NS} ns' in repeated.detail and "last state's" in older.detail
    assert loop.counters.samples == 1 and loop.previous_stamp == PERIOD_NS


def test_lock_step_a_state_beyond_the_next_sample_was_answered_by_another_node():
    loop, values = make_loop(True)
    path = build.path(typed('trajectory', values['trajectory']).path)
    give_setpoint(loop, path, 0)
    assert loop.on_state(0, (1.7, 1.6), (0.0, 0.0)).verdict is Verdict.ANSWERED
    assert loop.latest_plausible_stamp() == PERIOD_NS
    outcome = loop.on_state(3 * PERIOD_NS, (1.7, 1.6), (0.0, 0.0))
    assert outcome.verdict is Verdict.BEYOND_NEXT and loop.counters.samples == 1


def test_real_time_interpolates_holds_and_counts_the_periods_since_the_last_answer():
    now = [0]
    loop, values = make_loop(False, wall_clock_ns=lambda: now[0])
    path = build.path(typed('trajectory', values['trajectory']).path)
    q, qd = (1.7, 1.6), (0.0, 0.0)
    assert loop.on_state(0, q, qd).verdict is Verdict.NO_SETPOINT
    for k in (0, 2):
        give_setpoint(loop, path, k)
    first = loop.on_state(PERIOD_NS, q, qd)  # between the two: interpolated
    assert first.verdict is Verdict.ANSWERED and first.answer.periods == 1
    late = loop.on_state(4 * PERIOD_NS, q, qd)  # beyond the span: held, three periods on
    assert late.answer.periods == 3 and loop.counters.held_setpoints == 1
    assert loop.counters.no_setpoint == 1 and loop.counters.samples == 2
    # beyond the wall clock plus state_timeout: refused
    ahead = loop.on_state(4 * PERIOD_NS + round(loop.state_timeout_s * 1e9) + 1, q, qd)
    assert ahead.verdict is Verdict.AHEAD and 'ahead of the schedule' in ahead.detail
    assert loop.previous_stamp == 4 * PERIOD_NS


def test_real_time_input_goes_stale_once_and_is_fresh_with_the_next_state():
    loop, _ = make_loop(False)
    timeout = loop.state_timeout_s
    assert not loop.went_stale(100.0)  # nothing came yet: nothing to miss
    assert not loop.arrived(1.0)
    assert not loop.went_stale(1.0 + timeout)
    assert loop.went_stale(1.0 + 1.01 * timeout) and loop.stale
    assert not loop.went_stale(1.0 + 2 * timeout)  # reported once
    assert loop.counters.stale_events == 1
    assert loop.arrived(5.0) and not loop.stale


def test_the_counters_are_a_dataclass_published_by_their_names():
    loop, _ = make_loop(True)
    counted = loop.counters.as_dict()
    assert set(counted) >= {'samples', 'rejected_states', 'waited_for_setpoint',
                            'held_setpoints', 'no_setpoint', 'gain_changes', 'stale_events',
                            'rejected_setpoints', 'states_after_run', 'intruder_events',
                            'ignored_states', 'inactive_states'}
    assert set(counted.values()) == {0}
