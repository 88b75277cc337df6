"""After a stall, the real-time trajectory works off its backlog over several batches (the
plant's loop: test_plant_loop), a real rclpy node in this process."""
import time

import pytest
import rclpy
from graph_support import configured
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from scara_smc.nodes.messages import to_time
from scara_smc.nodes.trajectory_node import TrajectoryNode


@pytest.fixture
def trajectory():
    rclpy.init()
    node = configured(TrajectoryNode(parameter_overrides=[
        Parameter('required_subscriber', value=''), Parameter('time_mode', value='real_time'),
        Parameter('path.hold_duration', value=3.0)]))
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def test_a_stalled_trajectory_publishes_its_backlog_a_share_of_each_batch_and_skips_none(
        trajectory):
    node = trajectory
    node._gate._open = True  # no subscribers here: let the setpoints out
    node._on_first_state(JointState(header=JointState().header.__class__(
        stamp=to_time(time.time_ns()))))
    lookahead, batch = node._lookahead, node._batch
    assert node._next == lookahead + 1 and node._catch_up_batches == 0
    stall_ns = 2_000_000_000  # woken 2 s late: 2000 setpoints due at once
    node._monotonic_origin_ns -= stall_ns  # (the run started 2 s earlier on this clock)
    node.deadline_clock.origin_ns -= stall_ns
    steps = []
    for _ in range(10_000):
        before, cuts = node._next, node._catch_up_batches
        now = time.monotonic_ns()
        node.on_deadline(now)
        steps.append(node._next - before)
        if node._catch_up_batches == cuts:  # caught up: everything due is out
            due = (now - node._monotonic_origin_ns) // node._period_ns + lookahead
            assert node._next == min(due, node._last_sample) + 1
            break
    # a share of a batch (0.1 ms here) holds a few setpoints, never the 2000 of the stall,
    # and more than the batch's own: the backlog shrinks every batch
    assert len(steps) >= 3 and max(steps) < stall_ns // node._period_ns // 2
    assert all(step > batch for step in steps[:-1])
    assert node._catch_up_batches == len(steps) - 1


def test_an_announced_start_sends_the_first_setpoints_before_sample_0_and_fixes_t0(
        trajectory):
    """The plant announces sample 0's stamp ahead of it (start_lead_periods): the first
    setpoints go out at once, stamped from it, and a joint state after it changes nothing."""
    node = trajectory
    node._gate._open = True
    lead_ns = 200_000_000
    t0 = time.time_ns() + lead_ns
    announced_at = time.monotonic_ns()
    node._on_run_start(to_time(t0))
    assert node._origin_ns == t0 and node._next == node._lookahead + 1
    assert not node._start_subs  # both ways of learning t0 are closed
    assert 0 < node._start_ahead_ms <= lead_ns * 1e-6  # setpoint 0 left before sample 0
    # the batches run on the plant's monotonic clock, from t0 (ahead of now)
    first_batch = node.deadline_clock.deadline_ns()
    phase_ns = node._phase_ns + node._batch * node._period_ns
    assert abs(first_batch - (announced_at + lead_ns + phase_ns)) < 50_000_000
    node._on_first_state(JointState(header=JointState().header.__class__(
        stamp=to_time(t0 + 3 * node._period_ns))))
    assert node._origin_ns == t0


def test_a_start_announced_too_late_for_sample_0_is_warned_with_the_parameter(trajectory,
                                                                              capfd):
    """A trajectory that learns t0 only after sample 0 (it had not discovered the plant's
    writers when the run started) says so: the first samples have no setpoint."""
    node = trajectory
    node._gate._open = True
    node._on_run_start(to_time(time.time_ns() - 50_000_000))  # sample 0 was 50 ms ago
    assert node._start_ahead_ms <= -50.0
    err = capfd.readouterr().err
    assert 'after sample 0' in err and 'start_lead_periods' in err and 'WARN' in err, err
