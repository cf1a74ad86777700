"""The simulated arm stepped as its node steps it (sim_stage.arm.arm): its three command
interfaces, the joint limits, the flange wrench's tare, sign and sensor model, its time base."""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from axis_models import node_sensor

from force_control import protocol
from force_control.ros.wire import LabelledArrayEncoder, TwistEncoder
from sim_stage.arm.arm import Arm, WrenchSensor
from sim_stage.arm.command_input import ArmCommandInput
from sim_stage.arm.params import ARM
from sim_stage.errors import StageError
from sim_stage.models.sensor import lowpass_samples
from sim_stage.servo_input import Rejected

URDF = (Path(__file__).resolve().parents[1] / 'config' / 'sim_arm.urdf').read_text(encoding='utf-8')
DOWN = np.array([0.0, 0.0, -0.005, 0.0, 0.0, 0.0])  # 5 mm/s down, in the base frame


def press(interface: str, seconds: float = 2.0) -> tuple[Arm, object]:
    """Move the tool down onto the plate (2 mm below the tip) through ``interface``."""
    arm = Arm(ARM.build({'servo_interface': interface}))
    sample = arm.sample()
    for _ in range(round(seconds * arm.config.rate_hz)):
        if interface == 'twist':
            command = DOWN
        else:
            rates = arm.joint_velocities_for(DOWN)
            command = rates if interface == 'joint_velocities' else arm.rest_command() + rates * arm.config.dt_s
        arm.advance(command)
        sample = arm.sample()
    return arm, sample


def test_at_the_start_the_tool_is_tared_and_out_of_contact() -> None:
    arm = Arm(ARM.build({}))
    assert np.abs(arm.true_wrench()).max() < 1e-9
    sample = arm.sample()
    assert np.abs(sample.force_n).max() < 0.5 and sample.spring_force_n == 0.0


@pytest.mark.parametrize('interface', ['joint_positions', 'joint_velocities', 'twist'])
def test_pressing_down_the_published_force_is_the_plates_push_along_tool0s_minus_z(interface: str) -> None:
    """tool0's z points down: the plate pushes the tool up, which the wrench says as -z (the
    environment's force on the tool, in tool0), as large as the spring's force once at rest."""
    arm, sample = press(interface)
    assert sample.spring_force_n > 20.0
    assert -sample.true_force_n[2] == pytest.approx(sample.spring_force_n, rel=0.02)
    assert -sample.force_n[2] == pytest.approx(sample.spring_force_n, rel=0.02)
    assert arm.limited_commands == 0


def test_the_three_interfaces_move_the_arm_alike_for_the_same_joint_rates() -> None:
    samples = [press(interface, 0.5)[1] for interface in ('joint_positions', 'joint_velocities', 'twist')]
    for other in samples[1:]:
        assert np.allclose(other.positions_rad, samples[0].positions_rad, atol=1e-12)


def test_a_command_past_a_joint_limit_is_clipped_there_and_counted() -> None:
    arm = Arm(ARM.build({}))
    past = arm.rest_command()
    past[5] = arm.upper_rad[5] + 1.0
    for _ in range(3):
        arm.advance(past)
    # Each step moves at most the velocity limit's worth, and never past the limit.
    assert arm.setpoint_rad[5] == pytest.approx(arm.config.model.home_rad[5] + 3 * math.pi / arm.config.rate_hz)
    assert arm.limited_commands == 3
    fast = Arm(ARM.build({'servo_interface': 'joint_velocities'}))
    fast.advance(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 10.0]))
    assert fast.setpoint_rad[5] - fast.config.model.home_rad[5] == pytest.approx(math.pi / fast.config.rate_hz)
    assert fast.limited_commands == 1


def test_the_same_configuration_gives_the_same_run_and_a_dropout_drops_the_whole_wrench() -> None:
    config = ARM.build({'sensor.dropout_probability': 0.2, 'sensor.force.seed': 4})
    runs = []
    for _ in range(2):
        arm = Arm(config)
        readings = []
        for _ in range(200):
            arm.advance(arm.rest_command())
            sample = arm.sample()
            readings.append(np.concatenate([sample.force_n, sample.torque_n_m]))
        runs.append(np.array(readings))
    assert np.array_equal(runs[0], runs[1], equal_nan=True)
    dropped = np.isnan(runs[0])
    assert dropped.any() and np.array_equal(dropped.all(axis=1), dropped.any(axis=1))


def test_the_stamps_are_the_ticks_and_move_only_before_the_first_sample() -> None:
    arm = Arm(ARM.build({'rate_hz': 1000.0}), start_ns=5_000)
    assert arm.stamp_ns(3) == 3_005_000 and arm.index_of(3_005_000) == 3 and arm.index_of(3_005_001) is None
    arm.restamp(7_000)
    arm.advance(arm.rest_command())
    with pytest.raises(StageError, match='restamp at sample 1'):
        arm.restamp(0)


@pytest.mark.parametrize(
    ('interface', 'values', 'says'),
    [
        ('joint_positions', [0.0, 0.0, 0.0, 0.0, 0.0, 7.0], 'wrist_3_joint = 7 rad is outside its limits [-6.28319, 6.28319] rad'),
        ('joint_velocities', [0.0, -3.2, 0.0, 0.0, 0.0, 0.0], 'shoulder_lift_joint = -3.2 rad/s is above its velocity limit 3.14159 rad/s'),
    ],
)  # fmt: skip
def test_a_command_past_a_joint_limit_is_refused_naming_the_joint_and_its_limit(
    interface: str, values: list[float], says: str
) -> None:
    arm = Arm(ARM.build({'servo_interface': interface}))
    command_input = ArmCommandInput.of(arm, 'base_link', 'tool0')
    data = LabelledArrayEncoder(6).encode(protocol.sample_echo(0), values)
    with pytest.raises(Rejected, match=re.escape(says)) as refused:
        command_input.decode(data, arm.flange_rotation)
    assert refused.value.kind == 'limit'
    inside = [min(max(v, -3.0), 3.0) for v in values]
    assert np.array_equal(
        command_input.decode(LabelledArrayEncoder(6).encode('', inside), arm.flange_rotation).values, inside
    )


@pytest.mark.parametrize(
    ('interface', 'data', 'kind', 'says'),
    [
        ('joint_velocities', LabelledArrayEncoder(6).encode('', [0.0, math.nan, 0.0, 0.0, 0.0, 0.0]), 'non-finite',
         'ignored a joint_velocities command of [0.0, nan, 0.0, 0.0, 0.0, 0.0] rad/s: expected finite values'),
        ('joint_positions', LabelledArrayEncoder(7).encode('', [0.0] * 7), 'size',
         'ignored a joint_positions command with 7 elements: expected 6, one per joint (rad)'),
        ('twist', TwistEncoder('world', (0.0, 0.0, 1.0)).encode(0, 0.01), 'frame',
         "ignored a twist in frame 'world': expected 'base_link' or 'tool0'"),
        ('twist', TwistEncoder('tool0', (0.0, 0.0, 1.0)).encode(0, math.inf), 'non-finite',
         'ignored a twist with a non-finite component'),
    ],
    ids=['nan-velocity', 'seven-positions', 'twist-unknown-frame', 'twist-inf'],
)  # fmt: skip
def test_a_non_finite_command_a_wrong_size_or_a_twist_in_an_unknown_frame_is_refused_with_its_reason(
    interface: str, data: bytes, kind: str, says: str
) -> None:
    arm = Arm(ARM.build({'servo_interface': interface}))
    with pytest.raises(Rejected, match=re.escape(says)) as refused:
        ArmCommandInput.of(arm, 'base_link', 'tool0').decode(data, arm.flange_rotation)
    assert refused.value.kind == kind


def test_the_joint_velocity_limits_are_the_urdfs() -> None:
    slower = URDF.replace('velocity="3.141592653589793"', 'velocity="1.5"')
    arm = Arm(replace(ARM.build({'servo_interface': 'joint_velocities'}), urdf=slower))
    assert np.array_equal(arm.velocity_limit_rad_per_s, np.full(6, 1.5))
    arm.advance(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 10.0]))
    assert arm.setpoint_rad[5] - arm.config.model.home_rad[5] == pytest.approx(1.5 / arm.config.rate_hz)
    with pytest.raises(Rejected, match=re.escape('above its velocity limit 1.5 rad/s')):
        ArmCommandInput.of(arm, 'base_link', 'tool0').decode(
            LabelledArrayEncoder(6).encode('', [0.0, 1.6, 0.0, 0.0, 0.0, 0.0]), arm.flange_rotation()
        )


KEEP_BODIES = '<mujoco><compiler fusestatic="false" discardvisual="true" balanceinertia="true"/></mujoco>'


@pytest.mark.parametrize(
    ('urdf', 'says'),
    [
        ('not a URDF', 'is not one sim_arm simulates: the robot description is not a URDF pinocchio can read'),
        (URDF.replace('"tool0"', '"flange"'), "gives MuJoCo no body 'tool0'"),
        (URDF.replace(KEEP_BODIES, ''), "gives MuJoCo no body 'tool_tip'"),
        (URDF.replace('tool_tip', 'tip'), "has no frame 'tool_tip' (the tip of the chain)"),
        # The wrist's last joint fixed: five joints from base_link to tool_tip.
        (re.sub(r'(<joint name="wrist_3_joint" type=)"revolute"', r'\1"fixed"', URDF), 'has 5 joints'),
    ],
    ids=['not-urdf', 'no-tool0', 'tool0-fused', 'no-tool-tip', 'five-joints'],
)
def test_a_urdf_that_is_not_the_simulated_arm_is_refused_with_its_reason(urdf: str, says: str) -> None:
    with pytest.raises(StageError, match=re.escape(says)):
        Arm(replace(ARM.build({}), urdf=urdf))


def test_the_sensors_low_pass_follows_a_step_as_a_first_order_filter() -> None:
    """sensor.lowpass_hz: the cell's filter, on every component (here the force's z)."""
    cutoff, rate = 20.0, 500.0
    params = node_sensor(noise_std_n=0.0, range_n=200.0, bits=0, lowpass_samples=lowpass_samples(cutoff, rate))
    sensor = WrenchSensor(params, params)
    step = np.array([0.0, 0.0, 10.0, 0.0, 0.0, 0.0])
    first = sensor.measure(np.zeros(6))
    readings = [sensor.measure(step)[2] for _ in range(50)]
    tau = rate / (2 * math.pi * cutoff)  # samples
    expected = [10.0 * (1 - math.exp(-(n + 1) / tau)) for n in range(50)]
    assert first[2] == 0.0 and np.allclose(readings, expected, rtol=1e-12)
    plain = WrenchSensor(node_sensor(noise_std_n=0.0, range_n=200.0, bits=0), params)
    plain.measure(np.zeros(6))
    assert plain.measure(step)[2] == 10.0
