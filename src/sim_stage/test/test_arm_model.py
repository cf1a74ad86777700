"""The simulated arm's description and physics: the URDF against UR's published table, pinocchio
and MuJoCo against each other, the flange sensor's sign and frame, the plate's spring."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from force_control.core.chain import Chain
from sim_stage.arm.arm import Arm
from sim_stage.arm.description import FLANGE, TOOL_MASS_KG, TOOL_TIP, UR5E, dh_transform, joint_names, urdf
from sim_stage.arm.model import HOME_RAD, ArmModelParams, Indices, build, flange_reading, spring_force_n
from sim_stage.arm.params import ARM

CONFIG = Path(__file__).resolve().parents[1] / 'config'
URDF = (CONFIG / 'sim_arm.urdf').read_text(encoding='utf-8')
MODEL = ARM.build({}).model  # sim_arm's defaults
G = 9.81


def dh_forward(q: np.ndarray) -> np.ndarray:
    """UR's DH chain: the flange's pose for joint angles ``q``."""
    pose = np.eye(4)
    for row, angle in zip(UR5E, q, strict=True):
        c, s = math.cos(angle), math.sin(angle)
        turn = np.array([[c, -s, 0.0, 0.0], [s, c, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
        pose = pose @ turn @ dh_transform(row.a_m, row.d_m, row.alpha_rad)
    return pose


def test_the_installed_urdf_is_the_generators_output() -> None:
    assert URDF == urdf(), 'config/sim_arm.urdf is stale: run python -m sim_stage.arm.description > it'


def test_pinocchio_mujoco_and_urs_dh_table_put_the_flange_at_the_same_pose() -> None:
    robot = pin.buildModelFromXML(URDF)
    kinematics = robot.createData()
    model = mujoco.MjModel.from_xml_string(URDF)
    data = mujoco.MjData(model)
    assert tuple(robot.names[1:]) == joint_names() == tuple(model.joint(i).name for i in range(model.njnt))
    for q in np.random.default_rng(7).uniform(-math.pi, math.pi, (20, 6)):
        expected = dh_forward(q)
        pin.framesForwardKinematics(robot, kinematics, q)
        assert np.allclose(kinematics.oMf[robot.getFrameId(FLANGE)].homogeneous, expected, atol=1e-12)
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        flange = model.body(FLANGE).id
        assert np.allclose(data.xpos[flange], expected[:3, 3], atol=1e-12)
        assert np.allclose(data.xmat[flange].reshape(3, 3), expected[:3, :3], atol=1e-12)


def test_each_link_carries_urs_mass_at_urs_centre_of_mass() -> None:
    robot = pin.buildModelFromXML(URDF)
    kinematics = robot.createData()
    q = np.random.default_rng(3).uniform(-math.pi, math.pi, 6)
    pin.forwardKinematics(robot, kinematics, q)
    pose = np.eye(4)
    for i, (row, angle) in enumerate(zip(UR5E, q, strict=True), start=1):
        c, s = math.cos(angle), math.sin(angle)
        turn = np.array([[c, -s, 0.0, 0.0], [s, c, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
        pose = pose @ turn @ dh_transform(row.a_m, row.d_m, row.alpha_rad)  # UR's frame i, at the link's end
        centre = pose[:3, :3] @ np.array(row.com_m) + pose[:3, 3]
        mass = row.mass_kg
        if i == 6:  # pinocchio merges the fixed flange and its tool (0.05 m along tool0's z) into wrist_3
            tool = pose[:3, :3] @ np.array([0.0, 0.0, 0.05]) + pose[:3, 3]
            centre, mass = (mass * centre + TOOL_MASS_KG * tool) / (mass + TOOL_MASS_KG), mass + TOOL_MASS_KG
        inertia = robot.inertias[i]
        assert np.allclose(kinematics.oMi[i].act(inertia.lever), centre, atol=1e-12), row.link
        assert inertia.mass == pytest.approx(mass, abs=1e-12), row.link


@pytest.fixture(scope='module')
def home() -> tuple[mujoco.MjModel, mujoco.MjData, Indices]:
    model = build(URDF, MODEL)
    data = mujoco.MjData(model)
    at = Indices.of(model)
    data.qpos[at.qpos] = HOME_RAD
    data.ctrl[at.position_actuators] = HOME_RAD
    mujoco.mj_forward(model, data)
    return model, data, at


def test_the_flange_sensor_reads_the_tools_weight_in_tool0_at_rest(
    home: tuple[mujoco.MjModel, mujoco.MjData, Indices],
) -> None:
    """What the flange exerts on the tool: its weight held up, in tool0 (here pointing down)."""
    model, data, at = home
    force, torque = flange_reading(data, at)
    rotation = data.xmat[at.flange].reshape(3, 3)  # tool0 in the base
    assert rotation[:, 2] == pytest.approx([0.0, 0.0, -1.0], abs=1e-12)  # the tool points down
    assert force == pytest.approx(rotation.T @ np.array([0.0, 0.0, TOOL_MASS_KG * G]), abs=1e-9)
    assert np.abs(torque).max() < 1e-9  # the tool's centre of mass is on the flange's axis
    assert model.body(TOOL_TIP).parentid[0] == at.flange


def press(
    params: ArmModelParams, tip_motion_m: np.ndarray, seconds: float = 2.0
) -> tuple[np.ndarray, float, np.ndarray]:
    """Move the tip by ``tip_motion_m`` (base frame) from home, ramped, and hold: (the environment's
    force on the tool in the base frame from the tared sensor, the spring force, the plate's normal)."""
    model = build(URDF, params)
    data = mujoco.MjData(model)
    at = Indices.of(model)
    data.qpos[at.qpos] = HOME_RAD
    data.ctrl[at.position_actuators] = HOME_RAD
    mujoco.mj_forward(model, data)
    tare, _ = flange_reading(data, at)
    jacobian = np.zeros((3, model.nv))
    mujoco.mj_jacBody(model, data, jacobian, None, at.tip)
    step = np.linalg.pinv(jacobian[:, at.qvel]) @ tip_motion_m
    steps = round(seconds / params.timestep_s)
    for k in range(steps):
        data.ctrl[at.position_actuators] = np.array(HOME_RAD) + min(1.0, 2.0 * k / steps) * step
        mujoco.mj_step(model, data)
    force, _ = flange_reading(data, at)
    environment = data.xmat[at.flange].reshape(3, 3) @ -(force - tare)
    normal = np.array(params.plate_normal) / np.linalg.norm(params.plate_normal)
    return environment, spring_force_n(model, data, at), normal


def test_pressing_on_a_table_the_tared_sensor_reads_the_springs_force_pushing_the_tool_back() -> None:
    environment, spring, normal = press(MODEL, np.array([0.0, 0.0, -0.006]))
    assert spring > 10.0  # the tip went 6 mm down onto a plate 2 mm below it
    assert float(environment @ normal) == pytest.approx(spring, rel=0.01)  # static: the spring's force, up


def test_pressing_on_a_wall_the_force_is_along_the_walls_normal() -> None:
    """A wall facing -x of the base, 2 mm in front of the tip: the tool pushed along +x."""
    tip = np.array([-0.4919, -0.1333, 0.3759])
    wall = replace(MODEL, plate_position_m=tuple(tip + np.array([0.014, 0.0, 0.0])), plate_normal=(-1.0, 0.0, 0.0))
    environment, spring, normal = press(wall, np.array([0.006, 0.0, 0.0]))
    assert spring > 10.0
    assert float(environment @ normal) == pytest.approx(spring, rel=0.01)
    assert environment[0] < -10.0  # pushed back along -x


def test_the_joint_servos_hold_the_arm_against_gravity(home: tuple[mujoco.MjModel, mujoco.MjData, Indices]) -> None:
    model, _, at = home
    data = mujoco.MjData(model)
    data.qpos[at.qpos] = HOME_RAD
    data.ctrl[at.position_actuators] = HOME_RAD
    for _ in range(2000):
        mujoco.mj_step(model, data)
    assert np.abs(data.qpos[at.qpos] - HOME_RAD).max() < 1e-9
    # The tip: 0.1 m of rod and the ball's 12 mm below the flange.
    assert data.xpos[at.tip][2] == pytest.approx(dh_forward(np.array(HOME_RAD))[2, 3] - 0.112, abs=1e-6)


def test_pinocchios_chain_of_the_urdf_is_mujocos_arm() -> None:
    """The controller's kinematics (pinocchio) and the simulation's (MuJoCo) read the same URDF
    alike: tool0's pose at home and at random poses, to 1e-9."""
    arm = Arm(ARM.build({}))
    chain = Chain(URDF, 'base_link', 'tool0')
    assert chain.joint_names == arm.joints
    rng = np.random.default_rng(3)
    for q in (np.array(HOME_RAD), np.array(HOME_RAD) + rng.uniform(-0.5, 0.5, 6)):
        arm.data.qpos[arm.at.qpos] = q
        mujoco.mj_kinematics(arm.model, arm.data)
        chain.update(q)
        assert np.allclose(chain.position, arm.data.xpos[arm.at.flange], atol=1e-9)
        assert np.allclose(chain.rotation, arm.flange_rotation(), atol=1e-9)
