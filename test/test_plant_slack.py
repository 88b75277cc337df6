"""The real-time plant keeps its diagnostics out of the time its next deadline needs, a real
rclpy node in this process (the runtime's calls made by hand)."""
import pytest
import rclpy
from graph_support import configured
from rclpy.parameter import Parameter

from scara_smc.nodes.plant_node import PlantNode


@pytest.fixture
def plant():
    rclpy.init()
    node = configured(PlantNode(parameter_overrides=[
        Parameter('required_subscriber', value=''), Parameter('time_mode', value='real_time'),
        Parameter('autostart', value=False), Parameter('start_lead_periods', value=0)]))
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def run_period(node, sample: int) -> None:
    """The deadline of ``sample`` (on time), then the controller's answer to it."""
    node.on_deadline(node.deadline_clock.deadline_ns())
    assert node._loop.sample == sample
    node._on_command((0.0, 0.0), node._loop.stamp_ns(sample))
    assert node._loop.awaiting_stamp is None  # answered


def test_diagnostics_go_out_in_a_slack_that_holds_them_else_after_the_next_sample(plant):
    node = plant
    node._gate._open = True
    node._first_sample()  # the real-time clock starts: sample 0 at once (no lead)
    run_period(node, 0)
    # a publish that took longer than any period: no slack holds it
    node._slack._cost_ns = 10 * node._period_ns
    node.on_diagnostics_timer()
    assert node._slack.due
    run_period(node, 1)
    assert node._slack.due  # not in the slack after the answer
    run_period(node, 2)  # waited a period: right after sample 2, before its answer
    assert not node._slack.due
    assert node._slack._cost_ns < 10 * node._period_ns  # what this publish took
    # a publish that takes nothing fits any slack: out at the answer
    node._slack._cost_ns = 0
    node.on_diagnostics_timer()
    node.on_deadline(node.deadline_clock.deadline_ns())
    node.deadline_clock.origin_ns += 10 ** 9  # the next deadline well ahead, however slow
    # this host runs the test
    assert node._slack.due
    node._on_command((0.0, 0.0), node._loop.stamp_ns(3))
    assert not node._slack.due
