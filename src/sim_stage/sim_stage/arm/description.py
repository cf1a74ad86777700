"""The simulated arm's URDF, written from the UR5e's published kinematic and inertial figures (pure).

The figures are Universal Robots' "DH Parameters for calculations of kinematics and dynamics"
(https://www.universal-robots.com/articles/ur/application-installation/dh-parameters-for-calculations-of-kinematics-and-dynamics/,
UR5e table: a, d, alpha, each link's mass and centre of mass) and the UR5e technical
specifications (https://www.universal-robots.com/products/ur5-robot/: +-360 deg working range and
180 deg/s on every joint; 150 N m on the base, shoulder and elbow joints, 28 N m on the wrists).
UR says the UR5e's inertia matrices are negligible and publishes none: each link's inertia here
is that of a solid cylinder of its mass along the link (stated below), and its geometry is
cylinders, a sketch of the arm, not its shape. The joint and link names are those of
Universal_Robots_ROS2_Description, so an arm user's names and the simulation's agree.

Beyond the arm: ``tool0`` (the flange frame, where the force/torque sensor is), and a tool
fixed to it - a rod ending in a ball (``tool_tip``), whose weight the sensor feels and tares.
The file config/sim_arm.urdf is this module's output (a test regenerates it); MuJoCo loads it
(its ``<mujoco>`` element keeps the fixed frames as bodies) and the controller reads it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

ROBOT_NAME = 'sim_arm'
BASE_LINK = 'base_link'
FLANGE = 'tool0'
TOOL_TIP = 'tool_tip'


@dataclass(frozen=True)
class Link:
    """One row of UR's table: the DH parameters of the joint's link and the link's dynamics."""

    joint: str
    link: str
    a_m: float
    d_m: float
    alpha_rad: float
    mass_kg: float
    com_m: tuple[float, float, float]  # in the link's DH frame (at its distal end)
    effort_n_m: float
    radius_m: float  # the cylinder the inertia and the geometry are drawn with


UR5E = (
    Link('shoulder_pan_joint', 'shoulder_link', 0.0, 0.1625, math.pi / 2, 3.761, (0.0, -0.02561, 0.00193), 150.0, 0.06),
    Link('shoulder_lift_joint', 'upper_arm_link', -0.425, 0.0, 0.0, 8.058, (0.2125, 0.0, 0.11336), 150.0, 0.054),
    Link('elbow_joint', 'forearm_link', -0.3922, 0.0, 0.0, 2.846, (0.15, 0.0, 0.0265), 150.0, 0.04),
    Link('wrist_1_joint', 'wrist_1_link', 0.0, 0.1333, math.pi / 2, 1.37, (0.0, -0.0018, 0.01634), 28.0, 0.035),
    Link('wrist_2_joint', 'wrist_2_link', 0.0, 0.0997, -math.pi / 2, 1.3, (0.0, 0.0018, 0.01634), 28.0, 0.035),
    Link('wrist_3_joint', 'wrist_3_link', 0.0, 0.0996, 0.0, 0.365, (0.0, 0.0, -0.001159), 28.0, 0.032),
)
JOINT_LIMIT_RAD = 2.0 * math.pi  # +-360 deg
VELOCITY_LIMIT_RAD_PER_S = math.pi  # 180 deg/s
BASE_MASS_KG = 4.0  # not in UR's table: the base is fixed to the world, its mass moves nothing
# The tool: a rod along the flange's z axis ending in a ball, fixed to the flange.
TOOL_MASS_KG = 0.2
TOOL_LENGTH_M = 0.1
TOOL_RADIUS_M = 0.01
TIP_RADIUS_M = 0.012


def dh_transform(a_m: float, d_m: float, alpha_rad: float) -> FloatArray:
    """The constant part of a DH row, Tz(d) Tx(a) Rx(alpha), as a 4x4 homogeneous matrix."""
    c, s = math.cos(alpha_rad), math.sin(alpha_rad)
    return np.array([[1.0, 0.0, 0.0, a_m], [0.0, c, -s, 0.0], [0.0, s, c, d_m], [0.0, 0.0, 0.0, 1.0]])


def _cylinder_inertia(mass_kg: float, radius_m: float, length_m: float) -> tuple[float, float, float]:
    """Principal moments of a solid cylinder along z: (I_xx, I_yy, I_zz)."""
    transverse = mass_kg * (3.0 * radius_m**2 + length_m**2) / 12.0
    return transverse, transverse, mass_kg * radius_m**2 / 2.0


def _rpy_of(rotation: FloatArray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (fixed axes x, y, z) of a rotation matrix."""
    pitch = math.asin(max(-1.0, min(1.0, -rotation[2, 0])))
    roll = math.atan2(rotation[2, 1], rotation[2, 2])
    yaw = math.atan2(rotation[1, 0], rotation[0, 0])
    return roll, pitch, yaw


def _z_to(direction: FloatArray) -> FloatArray:
    """A rotation taking +z onto the unit ``direction``."""
    z = direction / np.linalg.norm(direction)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _number(value: float) -> str:
    """A number as the shortest text that reads back as exactly it (0 for -0)."""
    value = float(value)
    return '0' if value == 0 else repr(value).removesuffix('.0')


def _origin(xyz: FloatArray | tuple[float, ...], rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> str:
    return f'<origin xyz="{" ".join(_number(v) for v in xyz)}" rpy="{" ".join(_number(v) for v in rpy)}"/>'


def _inertial(mass_kg: float, com: FloatArray, rotation: FloatArray, moments: tuple[float, float, float]) -> str:
    """An <inertial> whose principal axes are ``rotation``'s columns (the tensor turned into the link frame)."""
    tensor = rotation @ np.diag(moments) @ rotation.T
    (ixx, ixy, ixz), (_, iyy, iyz), (_, _, izz) = tensor
    return (
        f'    <inertial>\n      {_origin(com)}\n      <mass value="{_number(mass_kg)}"/>\n'
        f'      <inertia ixx="{_number(ixx)}" ixy="{_number(ixy)}" ixz="{_number(ixz)}" '
        f'iyy="{_number(iyy)}" iyz="{_number(iyz)}" izz="{_number(izz)}"/>\n    </inertial>\n'
    )


def _cylinder(name: str, start: FloatArray, end: FloatArray, radius_m: float, collide: bool) -> str:
    """Visual (and collision, if ``collide``) cylinder from ``start`` to ``end`` in the link frame."""
    axis = end - start
    length = float(np.linalg.norm(axis))
    if length < 1e-6:
        axis, length = np.array([0.0, 0.0, 1.0]), 2.0 * radius_m
    rpy = _rpy_of(_z_to(axis))
    middle = (start + end) / 2.0
    shape = f'<geometry><cylinder radius="{_number(radius_m)}" length="{_number(length)}"/></geometry>'
    text = f'    <visual name="{name}">{_origin(middle, rpy)}{shape}</visual>\n'
    if collide:
        text += f'    <collision name="{name}">{_origin(middle, rpy)}{shape}</collision>\n'
    return text


def urdf(links: tuple[Link, ...] = UR5E) -> str:
    """The arm's URDF: base_link, the six revolute joints, tool0 and the tool ending at tool_tip."""
    parts = [
        f'<?xml version="1.0"?>\n<!-- Written by sim_stage.arm.description from the UR5e\'s published figures; '
        'do not edit (a test regenerates it). -->\n'
        f'<robot name="{ROBOT_NAME}">\n'
        '  <mujoco><compiler fusestatic="false" discardvisual="true" balanceinertia="true"/></mujoco>\n'
        f'  <link name="{BASE_LINK}">\n'
        + _inertial(BASE_MASS_KG, np.array([0.0, 0.0, 0.03]), np.eye(3), _cylinder_inertia(BASE_MASS_KG, 0.075, 0.06))
        + _cylinder('base', np.zeros(3), np.array([0.0, 0.0, 0.06]), 0.075, collide=False)
        + '  </link>\n'
    ]
    parent, placement = BASE_LINK, np.eye(4)
    for row in links:
        parts.append(
            f'  <joint name="{row.joint}" type="revolute">\n'
            f'    <parent link="{parent}"/>\n    <child link="{row.link}"/>\n'
            f'    {_origin(placement[:3, 3], _rpy_of(placement[:3, :3]))}\n    <axis xyz="0 0 1"/>\n'
            f'    <limit lower="{_number(-JOINT_LIMIT_RAD)}" upper="{_number(JOINT_LIMIT_RAD)}" '
            f'effort="{_number(row.effort_n_m)}" velocity="{_number(VELOCITY_LIMIT_RAD_PER_S)}"/>\n'
            '  </joint>\n'
        )
        # The link's frame turns with its joint; UR's DH frame of the link is at its distal end.
        distal = dh_transform(row.a_m, row.d_m, row.alpha_rad)
        com = distal[:3, :3] @ np.array(row.com_m) + distal[:3, 3]
        segment = distal[:3, 3]
        length = max(float(np.linalg.norm(segment)), 2.0 * row.radius_m)
        along = _z_to(segment) if np.linalg.norm(segment) > 1e-9 else np.eye(3)
        parts.append(
            f'  <link name="{row.link}">\n'
            + _inertial(row.mass_kg, com, along, _cylinder_inertia(row.mass_kg, row.radius_m, length))
            + _cylinder(row.link, np.zeros(3), segment, row.radius_m, collide=False)
            + '  </link>\n'
        )
        parent, placement = row.link, distal
    parts.append(
        f'  <joint name="{FLANGE}_fixed_joint" type="fixed">\n    <parent link="{parent}"/>\n'
        f'    <child link="{FLANGE}"/>\n    {_origin(placement[:3, 3], _rpy_of(placement[:3, :3]))}\n  </joint>\n'
        f'  <link name="{FLANGE}">\n'
        + _inertial(
            TOOL_MASS_KG,
            np.array([0.0, 0.0, TOOL_LENGTH_M / 2.0]),
            np.eye(3),
            _cylinder_inertia(TOOL_MASS_KG, TOOL_RADIUS_M, TOOL_LENGTH_M),
        )
        + _cylinder('tool', np.zeros(3), np.array([0.0, 0.0, TOOL_LENGTH_M]), TOOL_RADIUS_M, collide=False)
        + f'    <collision name="{TOOL_TIP}_ball">{_origin((0.0, 0.0, TOOL_LENGTH_M))}'
        f'<geometry><sphere radius="{_number(TIP_RADIUS_M)}"/></geometry></collision>\n'
        '  </link>\n'
        f'  <joint name="{TOOL_TIP}_fixed_joint" type="fixed">\n    <parent link="{FLANGE}"/>\n'
        f'    <child link="{TOOL_TIP}"/>\n    {_origin((0.0, 0.0, TOOL_LENGTH_M + TIP_RADIUS_M))}\n  </joint>\n'
        f'  <link name="{TOOL_TIP}"/>\n'
        '</robot>\n'
    )
    return ''.join(parts)


def joint_names(links: tuple[Link, ...] = UR5E) -> tuple[str, ...]:
    """The arm's joints in the URDF's order (the order of every command and joint state)."""
    return tuple(row.joint for row in links)


if __name__ == '__main__':
    print(urdf(), end='')
