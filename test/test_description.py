"""The robot description: the URDF's kinematics and inertias are the model's."""
import math
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np
import pytest

from scara_smc.core.arm import forward_kinematics, mass_matrix
from scara_smc.core.description import link_inertias, link_points, lumped_parameters
from scara_smc.params import build, parameters
from scara_smc.params.node_parameters import typed

ROOT = Path(__file__).resolve().parent.parent
VALUES = parameters.node_values('plant')
ARM = build.arm_parameters(typed('plant', VALUES).arm)


def _transform(xyz, angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, xyz[0]], [s, c, xyz[1]], [0.0, 0.0, 1.0]])


def urdf_tip(text: str, q) -> tuple[float, float]:
    """The tool frame's origin in base_link: the joint origins and rotations composed."""
    robot = ElementTree.fromstring(text)
    joints = {j.find('child').get('link'): j for j in robot.findall('joint')}
    angles = dict(zip(VALUES['joint_names'], q))
    chain, link = [], 'tool'
    while link in joints:
        chain.append(joints[link])
        link = joints[link].find('parent').get('link')
    assert link == VALUES['frame_id']
    pose = np.eye(3)
    for joint in reversed(chain):
        xyz = [float(v) for v in joint.find('origin').get('xyz').split()]
        angle = angles[joint.get('name')] if joint.get('type') == 'revolute' else 0.0
        pose = pose @ _transform(xyz, angle)
    return pose[0, 2], pose[1, 2]


@pytest.mark.parametrize('q1', np.linspace(-math.pi, math.pi, 7))
@pytest.mark.parametrize('q2', np.linspace(-2.5, 2.5, 6))
def test_urdf_forward_kinematics_equal_the_models(q1, q2):
    text = build.robot_description(typed('plant', VALUES))
    assert urdf_tip(text, (q1, q2)) == pytest.approx(forward_kinematics(ARM, (q1, q2)),
                                                     abs=1e-9)
    assert link_points(ARM, (q1, q2))[2] == pytest.approx(forward_kinematics(ARM, (q1, q2)))


def test_urdf_masses_and_inertias_give_the_papers_p1_p2_p3_and_mass_matrix():
    text = build.robot_description(typed('plant', VALUES))
    robot = ElementTree.fromstring(text)
    links = {link.get('name'): link for link in robot.findall('link')}
    m1 = float(links['link_1'].find('inertial/mass').get('value'))
    m2 = float(links['link_2'].find('inertial/mass').get('value'))
    inertias = link_inertias(ARM)
    assert (m1, m2) == pytest.approx((inertias.link1_mass, inertias.link2_mass), rel=1e-5)
    p = lumped_parameters(inertias, ARM.link1_length)
    assert p == pytest.approx((ARM.p1, ARM.p2, ARM.p3), rel=1e-12)
    # the two-link mass matrix from these masses and inertias, at a few elbow angles
    m = inertias
    for q2 in (0.0, 0.7, 2.0):
        c2 = math.cos(q2)
        m22 = m.link2_inertia + m.link2_mass * m.link2_com ** 2
        m12 = m22 + m.link2_mass * ARM.link1_length * m.link2_com * c2
        m11 = (m.link1_inertia + m.link1_mass * m.link1_com ** 2 + m22
               + m.link2_mass * (ARM.link1_length ** 2
                                 + 2 * ARM.link1_length * m.link2_com * c2))
        assert mass_matrix(ARM, (0.3, q2)) == pytest.approx((m11, m12, m12, m22), rel=1e-9)


def test_urdf_joints_and_limits_follow_the_parameters():
    robot = ElementTree.fromstring(build.robot_description(typed('plant', VALUES)))
    revolute = [j for j in robot.findall('joint') if j.get('type') == 'revolute']
    assert [j.get('name') for j in revolute] == VALUES['joint_names']
    assert [float(j.find('limit').get('effort')) for j in revolute] == VALUES['torque_limits']


def test_the_shipped_urdf_is_the_one_of_the_defaults():
    shipped = (ROOT / 'urdf' / 'scara_smc.urdf').read_text()
    assert shipped == build.robot_description(typed('plant', VALUES)), \
        'urdf/scara_smc.urdf is stale: python -m scara_smc.tools.write_urdf > urdf/scara_smc.urdf'
