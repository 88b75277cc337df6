"""The arm as a robot description: link masses and inertias consistent with p1, p2, p3, the
URDF text, and the points a viewer draws. ROS-free.

Inertias. Eq. (38) lumps the arm into three parameters, with lc_i the distance of link i's
centre of mass from its joint and I_i its inertia about that centre::

    p2 = I2 + m2 lc2^2,    p3 = m2 L1 lc2,    p1 = I1 + m1 lc1^2 + p2 + m2 L1^2

The paper gives no masses, so two choices close the system: each centre of mass is at the
middle of its link (lc_i = L_i / 2), and link 1 is a uniform rod about its joint
(I1 + m1 lc1^2 = m1 L1^2 / 3). Then m2 = p3 / (L1 lc2), I2 = p2 - m2 lc2^2,
m1 = 3 (p1 - p2 - m2 L1^2) / L1^2 and I1 = m1 L1^2 / 12; the mass matrix that a physics
engine builds from these equals the model's M(q) of eq. (38) for every q2.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from scara_smc.core.arm import ArmParameters, forward_kinematics

# What the URDF needs but the model does not have (drawing only, and the velocity bound a
# <limit> element must carry; the plant itself limits torque alone).
LINK_WIDTH = 0.04  # m, visual
LINK_HEIGHT = 0.03  # m, visual
JOINT_RADIUS = 0.03  # m, visual
JOINT_VELOCITY_LIMIT = 100.0  # rad/s: no limit in the model
LINK2_HEIGHT_OFFSET = 0.04  # m, link 2 drawn above link 1


@dataclass(frozen=True)
class LinkInertias:
    """Masses (kg), centre-of-mass distances from the joints (m) and inertias about the
    centres of mass, about z (kg m^2), as in the module docstring."""

    link1_mass: float
    link1_com: float
    link1_inertia: float
    link2_mass: float
    link2_com: float
    link2_inertia: float


def link_inertias(arm: ArmParameters) -> LinkInertias:
    """Masses and inertias that reproduce p1, p2, p3 (module docstring); ValueError if the
    parameters leave no positive mass or inertia under those choices."""
    l1, l2 = arm.link1_length, arm.link2_length
    lc1, lc2 = l1 / 2.0, l2 / 2.0
    m2 = arm.p3 / (l1 * lc2)
    i2 = arm.p2 - m2 * lc2 ** 2
    m1 = 3.0 * (arm.p1 - arm.p2 - m2 * l1 ** 2) / l1 ** 2
    i1 = m1 * l1 ** 2 / 12.0
    if not (m2 > 0 and i2 > 0 and m1 > 0):
        raise ValueError(f'p1 = {arm.p1}, p2 = {arm.p2}, p3 = {arm.p3} leave no positive '
                         'masses and inertias with the centres of mass at mid-link')
    return LinkInertias(m1, lc1, i1, m2, lc2, i2)


def lumped_parameters(inertias: LinkInertias, link1_length: float) -> tuple[float, float, float]:
    """p1, p2, p3 of eq. (38) from link masses and inertias (the inverse of link_inertias)."""
    m = inertias
    p2 = m.link2_inertia + m.link2_mass * m.link2_com ** 2
    p3 = m.link2_mass * link1_length * m.link2_com
    p1 = (m.link1_inertia + m.link1_mass * m.link1_com ** 2 + p2
          + m.link2_mass * link1_length ** 2)
    return p1, p2, p3


def link_points(arm: ArmParameters, q: Sequence[float]) -> list[tuple[float, float]]:
    """Base, elbow and tip in the base frame, m: the polyline a viewer draws."""
    elbow = (arm.link1_length * math.cos(q[0]), arm.link1_length * math.sin(q[0]))
    tip = forward_kinematics(arm, (q[0], q[1]))
    return [(0.0, 0.0), elbow, (tip[0], tip[1])]


def _inertial(mass: float, com: float, izz: float) -> str:
    # a thin link: the small x-y inertias keep the tensor valid for engines that check it
    small = izz / 100.0
    return (f'    <inertial>\n      <origin xyz="{com:.6g} 0 0"/>\n'
            f'      <mass value="{mass:.6g}"/>\n'
            f'      <inertia ixx="{small:.6g}" ixy="0" ixz="0" iyy="{izz:.6g}" iyz="0" '
            f'izz="{izz:.6g}"/>\n    </inertial>\n')


def _visual(length: float, z: float) -> str:
    return (f'    <visual>\n      <origin xyz="{length / 2:.6g} 0 {z:.6g}"/>\n'
            f'      <geometry><box size="{length:.6g} {LINK_WIDTH} {LINK_HEIGHT}"/></geometry>\n'
            f'    </visual>\n    <visual>\n      <origin xyz="0 0 {z:.6g}"/>\n'
            f'      <geometry><cylinder radius="{JOINT_RADIUS}" length="{LINK_HEIGHT}"/>'
            '</geometry>\n    </visual>\n')


def urdf(arm: ArmParameters, joint_names: Sequence[str], torque_limits: Sequence[float],
         base_frame: str = 'base_link', tool_frame: str = 'tool') -> str:
    """The URDF of the two-link arm: ``base_frame``, link_1, link_2 and ``tool_frame`` (at the
    tip, where the tip position of eq. (47) is), revolute joints about z named
    ``joint_names`` with the amplifiers' torque limits as effort limits."""
    m = link_inertias(arm)
    l1, l2 = arm.link1_length, arm.link2_length

    def joint(name, parent, child, x, effort):
        return (f'  <joint name="{name}" type="revolute">\n'
                f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
                f'    <origin xyz="{x:.6g} 0 0"/>\n    <axis xyz="0 0 1"/>\n'
                f'    <limit lower="{-math.pi:.6f}" upper="{math.pi:.6f}" effort="{effort:g}" '
                f'velocity="{JOINT_VELOCITY_LIMIT:g}"/>\n  </joint>\n')
    return (
        '<?xml version="1.0"?>\n'
        '<!-- scara_smc: the direct-drive SCARA arm of the experiment; lengths, masses and\n'
        '     inertias from the parameters (see scara_smc/core/description.py) -->\n'
        '<robot name="scara_smc">\n'
        f'  <link name="{base_frame}"/>\n'
        f'  <link name="link_1">\n{_inertial(m.link1_mass, m.link1_com, m.link1_inertia)}'
        f'{_visual(l1, 0.0)}  </link>\n'
        f'  <link name="link_2">\n{_inertial(m.link2_mass, m.link2_com, m.link2_inertia)}'
        f'{_visual(l2, LINK2_HEIGHT_OFFSET)}  </link>\n'
        f'  <link name="{tool_frame}"/>\n'
        + joint(joint_names[0], base_frame, 'link_1', 0.0, torque_limits[0])
        + joint(joint_names[1], 'link_1', 'link_2', l1, torque_limits[1])
        + f'  <joint name="tool_joint" type="fixed">\n    <parent link="link_2"/>\n'
          f'    <child link="{tool_frame}"/>\n    <origin xyz="{l2:.6g} 0 0"/>\n  </joint>\n'
        '</robot>\n')
