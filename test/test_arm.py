"""Kinematics and rigid-body model of the arm."""
import math

import numpy as np
import pytest

from scara_smc.core import arm as model
from scara_smc.params import build, parameters
from scara_smc.params.node_parameters import typed


@pytest.fixture(scope='module')
def arm():
    return build.arm_parameters(typed('controller', parameters.node_values('controller')).arm)


def as_matrix(m):
    return np.array(m).reshape(2, 2)


@pytest.mark.parametrize('q2', np.linspace(-math.pi, math.pi, 73))
def test_mass_matrix_is_symmetric_positive_definite(arm, q2):
    m = as_matrix(model.mass_matrix(arm, (0.3, q2)))
    assert m[0, 1] == m[1, 0]
    assert np.all(np.linalg.eigvalsh(m) > 0.0)


def test_parameters_that_make_mass_matrix_indefinite_are_refused():
    with pytest.raises(ValueError, match='positive definite'):
        model.ArmParameters(p1=0.2, p2=0.1168, p3=0.1630, link1_length=0.359,
                            link2_length=0.24)


@pytest.mark.parametrize('q', [(0.0, 0.5), (1.2, -2.0), (-2.5, 1.0), (3.0, 2.9)])
def test_jacobian_matches_finite_differences(arm, q):
    step = 1e-6
    numeric = np.zeros((2, 2))
    for j in range(2):
        dq = np.zeros(2)
        dq[j] = step
        plus = model.forward_kinematics(arm, tuple(np.array(q) + dq))
        minus = model.forward_kinematics(arm, tuple(np.array(q) - dq))
        numeric[:, j] = (np.array(plus) - np.array(minus)) / (2 * step)
    assert np.allclose(as_matrix(model.jacobian(arm, q)), numeric, atol=1e-9)


@pytest.mark.parametrize('elbow_sign', [1, -1])
@pytest.mark.parametrize('q1', np.linspace(-3.0, 3.0, 7))
@pytest.mark.parametrize('abs_q2', [0.2, 1.0, 1.6, 2.5, 3.0])
def test_inverse_kinematics_inverts_forward_kinematics(arm, elbow_sign, q1, abs_q2):
    q = (q1, elbow_sign * abs_q2)
    back = model.inverse_kinematics(arm, model.forward_kinematics(arm, q), elbow_sign)
    assert back == pytest.approx(q, abs=1e-9)


@pytest.mark.parametrize('point', [(0.7, 0.0), (0.05, 0.05), (0.0, 0.0)])
def test_inverse_kinematics_rejects_points_outside_the_annulus(arm, point):
    with pytest.raises(model.UnreachableError, match='outside the reachable annulus'):
        model.inverse_kinematics(arm, point)


def test_nominal_inertia_is_the_papers_closed_form(arm):
    mn = model.nominal_task_inertia(arm, (0.0, math.pi / 2))
    assert mn == pytest.approx((arm.p2 / arm.link2_length ** 2,
                                (arm.p1 - arm.p2) / arm.link1_length ** 2), rel=1e-12)
    assert mn == pytest.approx((2.03, 23.8), abs=0.05)  # MODEL.md's rounded values


@pytest.mark.parametrize('q', [(0.0, 1.0), (1.0, -0.7), (-2.0, 2.5)])
def test_task_space_inertia_inverts_the_input_gain(arm, q):
    jac = as_matrix(model.jacobian(arm, q))
    b2 = jac @ np.linalg.inv(as_matrix(model.mass_matrix(arm, q))) @ jac.T  # eq. (49)
    assert as_matrix(model.task_space_inertia(arm, q)) @ b2 == pytest.approx(np.eye(2), abs=1e-9)


def test_torque_is_jacobian_transpose_times_force(arm):
    q, force = (0.4, 1.1), (12.0, -7.0)
    jac = model.jacobian(arm, q)
    assert model.joint_torque(jac, force) == pytest.approx(tuple(as_matrix(jac).T @ force))
