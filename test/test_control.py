"""The chattering-free sliding-mode law."""
import dataclasses

import pytest

from scara_smc.core import arm as model
from scara_smc.core.laws.terms import sliding_surface
from scara_smc.params import build, parameters


@pytest.fixture()
def law():
    return build.controller_of(parameters.node_values('controller'))


def test_first_sample_at_rest_on_the_setpoint_commands_nothing(law):
    q = (1.0, 1.2)
    x = model.forward_kinematics(law.model.arm, q)
    out = law.update(q, (0.0, 0.0), x, (0.0, 0.0))
    assert out.force == (0.0, 0.0) and out.torque == (0.0, 0.0)


def test_force_follows_the_recursive_law_and_torque_is_its_jacobian_transpose(law):
    q, qd = (1.0, 1.2), (0.1, -0.2)
    x = model.forward_kinematics(law.model.arm, q)
    first = law.update(q, qd, (x[0] + 1e-3, x[1] - 2e-3), (0.05, 0.0))
    second = law.update(q, qd, (x[0] + 2e-3, x[1] - 1e-3), (0.05, 0.0))
    g, mn, period = law.gains, law.model.nominal_inertia, law.model.period
    for i in range(2):
        rate = (second.sliding[i] - first.sliding[i]) / period
        expected = first.force[i] + mn[i] * g.update_gain[i] * (
            g.lyapunov_rate[i] * second.sliding[i] + rate)
        assert second.force[i] == pytest.approx(expected, rel=1e-12)
    assert second.torque == pytest.approx(
        model.joint_torque(model.jacobian(law.model.arm, q), second.force), rel=1e-12)
    assert second.sliding == sliding_surface(g.sliding_slope, second.error, second.error_rate)


def test_saturated_force_is_what_is_stored(law):
    law.gains = dataclasses.replace(law.gains, force_limit=(5.0, 5.0))
    q = (1.0, 1.2)
    x = model.forward_kinematics(law.model.arm, q)
    for _ in range(50):  # a large persistent error drives F into the limit
        out = law.update(q, (0.0, 0.0), (x[0] + 0.05, x[1] + 0.05), (0.0, 0.0))
    assert out.force == (5.0, 5.0)
    # once the error reverses, F leaves the limit at once: no wound-up integral to unwind
    out = law.update(q, (0.0, 0.0), (x[0] - 0.05, x[1] - 0.05), (0.0, 0.0))
    assert out.force[0] < 5.0 and out.force[1] < 5.0
