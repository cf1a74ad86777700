"""The controller's joint interfaces on the simulated arm's URDF: the chain (pinocchio), the command, the faults."""

from __future__ import annotations

import dataclasses
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from force_control.config import CONTROLLER
from force_control.core.chain import Chain, ChainError
from force_control.core.controller import ControllerCore
from force_control.core.joint_command import JointCommand
from force_control.core.laws import FLAG_ADAPTING, FLAG_LEAD_LIMITED
from force_control.core.safety import StopReason
from force_control.protocol import STATE_FIELDS

URDF = (Path(__file__).resolve().parents[1] / 'config' / 'sim_arm.urdf').read_text(encoding='utf-8')
HOME = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])
AXIS = (0.0, 0.0, -1.0)  # the force axis in tool0: the plate pushes the tool back along -z
CONFIG = CONTROLLER.build({'command_interface': 'joint_positions', 'sensor_frame_id': 'tool0'})
PERIOD = 0.002
FIELD = {name: i for i, name in enumerate(STATE_FIELDS)}


def chain() -> Chain:
    return Chain(URDF, 'base_link', 'tool0')


def command(interface: str = 'joint_velocities', max_lead_m: float = 0.002, **arm: float) -> JointCommand:
    params = dataclasses.replace(CONFIG.arm, **arm)
    return JointCommand(params, chain(), interface, AXIS, max_lead_m, PERIOD)


def test_the_chain_is_the_urdfs_arm() -> None:
    arm = chain()
    assert arm.joint_names == (
        'shoulder_pan_joint',
        'shoulder_lift_joint',
        'elbow_joint',
        'wrist_1_joint',
        'wrist_2_joint',
        'wrist_3_joint',
    )
    assert np.allclose(arm.velocity_limit, math.pi) and np.allclose(arm.upper_rad, 2 * math.pi)
    arm.update(HOME)
    # UR5e at home (the tool down): tool0 below the shoulder, its z axis down the base's.
    assert np.allclose(arm.rotation[:, 2], [0.0, 0.0, -1.0], atol=1e-9)


def test_the_jacobian_is_the_forward_kinematics_derivative() -> None:
    arm = chain()
    q = HOME + np.array([0.1, 0.2, -0.1, 0.3, 0.2, -0.4])
    arm.update(q)
    jacobian, position = arm.jacobian.copy(), arm.position.copy()
    step = 1e-7
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = step
        arm.update(q + dq)
        assert np.allclose((arm.position - position) / step, jacobian[:3, i], atol=1e-5)


@pytest.mark.parametrize(
    ('urdf', 'base', 'tip', 'says'),
    [
        (URDF, 'world', 'tool0', "no frame 'world' (the base of the chain)"),
        (URDF, 'base_link', 'ft_sensor', "no frame 'ft_sensor' (the tip of the chain)"),
        (URDF, 'tool0', 'base_link', "base frame 'tool0' moves with joint 'wrist_3_joint'"),
        ('<robot name="x"><link name=', 'base_link', 'tool0', 'not a URDF pinocchio can read'),
    ],
)
def test_a_description_without_the_chain_is_refused_naming_what_is_missing(
    urdf: str, base: str, tip: str, says: str
) -> None:
    with pytest.raises(ChainError, match=re.escape(says)):
        Chain(urdf, base, tip)


def test_fewer_than_six_joints_cannot_hold_the_pose() -> None:
    with pytest.raises(ChainError, match=r'has 5 joints .* need at least 6'):
        JointCommand(CONFIG.arm, Chain(URDF, 'base_link', 'wrist_2_link'), 'joint_velocities', AXIS, 0.002, PERIOD)


def test_the_velocity_moves_the_tool_along_the_force_axis_in_the_base_frame() -> None:
    joints = command()
    rates = joints.step(0.01, HOME, stopped=False)
    arm = joints.chain
    arm.update(HOME)
    twist = arm.jacobian @ rates
    # The force axis -z of tool0 is +z of the base at home (the tool points down): 10 mm/s up,
    # less what the least squares' damping (lambda = 0.01 m) costs: 0.13 %.
    assert np.allclose(twist[:3], [0.0, 0.0, 0.01], atol=2e-5)
    assert np.allclose(twist[3:], 0.0, atol=1e-5)
    exact = command(damping_m=0.0)
    arm.update(HOME)
    assert np.allclose(arm.jacobian @ exact.step(0.01, HOME, stopped=False), [0, 0, 0.01, 0, 0, 0], atol=1e-12)
    assert joints.manipulability == pytest.approx(0.082, abs=0.001)


def test_the_other_five_components_return_to_the_start_pose() -> None:
    joints = command(hold_gain_per_s=2.0)
    joints.step(0.0, HOME, stopped=False)  # the start pose
    moved = HOME + np.array([0.0, 0.0, 0.0, 0.0, 0.01, 0.01])
    rates = joints.step(0.0, moved, stopped=False)
    arm = joints.chain
    arm.update(HOME)
    start_position, start_rotation = arm.position.copy(), arm.rotation.copy()
    arm.update(moved)
    twist = arm.jacobian @ rates
    # Back towards the start: the tool's velocity points at where it was, off the axis only.
    offset = start_position - arm.position
    offset[2] = 0.0
    assert float(twist[:3] @ offset) > 0
    assert float(twist[3:] @ arm.rotation_error(start_rotation)) > 0


def test_a_command_past_a_joints_velocity_limit_is_scaled_down_whole() -> None:
    joints = command()
    slow = joints.step(0.01, HOME, stopped=False)
    fast = joints.step(100.0, HOME, stopped=False)
    assert joints.limited and joints.velocity_limited_count == 1
    assert np.max(np.abs(fast)) == pytest.approx(math.pi)
    assert np.allclose(fast / np.linalg.norm(fast), slow / np.linalg.norm(slow), atol=1e-3)


def test_the_position_reference_starts_from_the_measured_joints_and_its_lead_is_bounded() -> None:
    joints = command('joint_positions', max_lead_m=0.001)
    first = joints.step(0.01, HOME, stopped=False)
    assert np.allclose(first, HOME, atol=1e-3) and not joints.limited
    for _ in range(100):  # the arm does not move: the reference runs ahead, to the bound
        reference = joints.step(0.01, HOME, stopped=False)
    arm = joints.chain
    arm.update(HOME)
    assert np.linalg.norm(arm.jacobian[:3] @ (reference - HOME)) == pytest.approx(0.001)
    assert joints.limited and joints.lead_limited_count > 0


def test_a_joint_at_its_limit_and_a_pose_near_a_singularity_are_faults() -> None:
    joints = command(joint_limit_margin_rad=0.05)
    at_limit = HOME.copy()
    at_limit[5] = 2 * math.pi - 0.01
    joints.step(0.01, at_limit, stopped=False)
    assert joints.fault is not None and joints.fault.reason == StopReason.JOINT_LIMIT
    assert 'wrist_3_joint at 6.27319 rad' in joints.fault.detail
    stretched = HOME.copy()
    stretched[2] = 0.0  # the elbow straight: a singularity
    joints.step(0.01, stretched, stopped=False)
    assert joints.fault is not None and joints.fault.reason == StopReason.SINGULAR


def test_the_core_latches_a_fault_and_holds_the_measured_joints() -> None:
    config = CONTROLLER.build(
        {'command_interface': 'joint_positions', 'sensor_frame_id': 'tool0', 'arm.min_manipulability': 0.1}
    )
    core = ControllerCore(config)
    core.attach(JointCommand(config.arm, chain(), 'joint_positions', AXIS, 0.002, PERIOD))
    answer = core.sample(1_000_000, 0.0, 1_000_000, joints_rad=HOME)
    assert answer is not None and answer.joints is not None
    assert core.stop == StopReason.SINGULAR
    assert np.array_equal(answer.joints, HOME)
    assert np.array_equal(core.exit_joints(HOME + 0.1), HOME + 0.1)
    assert any('holding the joints at their positions' in notice.text for notice in core.notices)


def test_the_core_freezes_the_adaptation_while_the_joints_hold_the_reference_back() -> None:
    config = CONTROLLER.build(
        {
            'command_interface': 'joint_positions',
            'sensor_frame_id': 'tool0',
            'controller': 'ttca',
            'k_f': 0.5,
            'alpha': 1.0,
            'contact_threshold_n': 0.02,
            'position.max_lead_m': 1e-5,
        }
    )
    core = ControllerCore(config)
    core.attach(JointCommand(config.arm, chain(), 'joint_positions', AXIS, 1e-5, PERIOD))
    states = []
    for n in range(1, 400):  # the arm never moves: at home pressing 0.1 N
        answer = core.sample(n * 2_000_000, 0.1, n * 2_000_000, joints_rad=HOME)
        assert answer is not None and answer.state is not None and core.stop == 0
        states.append(answer.state)
    limited = [int(s[FIELD['flags']]) & FLAG_LEAD_LIMITED for s in states]
    assert all(limited[5:])
    assert not any(int(s[FIELD['flags']]) & FLAG_ADAPTING for s in states[5:])
    assert states[-1][FIELD['gamma_hat_m_per_n']] == states[5][FIELD['gamma_hat_m_per_n']]
    status = core.status()
    assert (
        status.level == 'warn' and 'joint command bounded' in status.message and 'adaptation frozen' in status.message
    )
    assert status.values['lead_limited_commands'] > 0


def test_the_1d_interfaces_never_load_pinocchio() -> None:
    code = (
        'import sys\n'
        'from force_control.config import DEFAULTS\n'
        'from force_control.core.controller import ControllerCore\n'
        'import force_control.nodes.controller_node\n'
        'core = ControllerCore(DEFAULTS)\n'
        'core.warm_up()\n'
        "print('pinocchio' in sys.modules)\n"
    )
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == 'False'
