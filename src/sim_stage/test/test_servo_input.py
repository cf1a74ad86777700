"""The stage's command input without ROS: each interface's message taken, or refused with a reason."""

from __future__ import annotations

import math

import pytest
from geometry_msgs.msg import TwistStamped
from rclpy.serialization import serialize_message

from force_control.protocol import sample_echo
from force_control.ros.wire import TwistEncoder, encode_float64_array
from sim_stage.servo_input import Command, Rejected, ServoInput

TWIST = ServoInput('twist', 'tool0', (0.0, 0.0, -1.0))


@pytest.mark.parametrize('interface', ['velocity', 'position'])
def test_an_array_of_one_element_is_taken_with_its_sample_echo(interface: str) -> None:
    servo = ServoInput(interface, 'ft_sensor', (0.0, 0.0, 1.0))
    assert servo.decode(encode_float64_array(sample_echo(7_000_000), [0.25])) == Command(0.25, 7_000_000, True)
    assert servo.decode(encode_float64_array('safe_stop', [0.0])) == Command(0.0, None, True)
    assert servo.decode(encode_float64_array('', [0.0])) == Command(0.0, None, False)


@pytest.mark.parametrize(
    ('values', 'kind', 'says'),
    [([0.1, 0.2], 'size', 'with 2 elements'), ([math.nan], 'non-finite', 'of nan'), ([], 'size', 'with 0 elements')],
)
def test_an_array_of_another_size_or_not_finite_is_refused(values: list[float], kind: str, says: str) -> None:
    with pytest.raises(Rejected, match=says) as rejected:
        ServoInput('position', 'ft_sensor', (0.0, 0.0, 1.0)).decode(encode_float64_array(sample_echo(1), values))
    assert rejected.value.kind == kind and 'position command' in rejected.value.reason


def test_a_twist_along_the_axis_is_its_speed_stamped_with_the_sample() -> None:
    data = TwistEncoder('tool0', (0.0, 0.0, 1.0)).encode(3_000_000, 0.02)  # +z: -0.02 along the stage's -z
    assert TWIST.decode(data) == Command(-0.02, 3_000_000, True)


def _twist(frame: str, linear: tuple[float, float, float], angular: tuple[float, float, float] = (0, 0, 0)) -> bytes:
    msg = TwistStamped()
    msg.header.frame_id = frame
    msg.twist.linear.x, msg.twist.linear.y, msg.twist.linear.z = linear
    msg.twist.angular.x, msg.twist.angular.y, msg.twist.angular.z = angular
    return bytes(serialize_message(msg))


@pytest.mark.parametrize(
    ('data', 'kind', 'says'),
    [
        (_twist('base_link', (0.0, 0.0, 0.1)), 'frame', "frame 'base_link': expected 'tool0'"),
        (_twist('tool0', (0.01, 0.0, 0.1)), 'off-axis', 'along \\[0.0, 0.0, -1.0\\]'),
        (_twist('tool0', (0.0, 0.0, 0.1), (0.0, 0.5, 0.0)), 'off-axis', 'angular \\[0.0, 0.5, 0.0\\]'),
        (_twist('tool0', (0.0, 0.0, math.inf)), 'non-finite', 'non-finite'),
        (b'\x00\x01\x00\x00\x05', 'malformed', 'malformed'),
    ],
    # Named, not by their bytes: rclpy's serializer leaves CDR's padding as the memory had it.
    ids=['another-frame', 'off-axis-linear', 'off-axis-angular', 'non-finite', 'malformed'],
)
def test_a_twist_in_another_frame_off_the_axis_or_not_finite_is_refused(data: bytes, kind: str, says: str) -> None:
    with pytest.raises(Rejected, match=says) as rejected:
        TWIST.decode(data)
    assert rejected.value.kind == kind
