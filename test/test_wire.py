"""The stage's fixed-layout encoders write what rclpy's serializer writes.

Byte for byte but for the alignment padding, which rclpy leaves uninitialised: compared
through rclpy's deserializer and by length.
"""

from __future__ import annotations

from geometry_msgs.msg import WrenchStamped
from hypothesis import given
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from sim_stage.wire import ClockEncoder, JointStateEncoder, WrenchEncoder

STAMPS = st.integers(min_value=0, max_value=2**31 * 10**9 - 1)
FLOATS = st.floats(allow_nan=False, width=64)
NAMES = st.text(alphabet='abcdefghijklmnopqrstuvwxyz_0123456789', max_size=20)


def _stamped(msg: WrenchStamped | JointState, stamp_ns: int) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 10**9)


@given(frame=NAMES, stamp_ns=STAMPS, force=FLOATS)
def test_wrench_bytes_equal_rclpys(frame: str, stamp_ns: int, force: float) -> None:
    msg = WrenchStamped()
    _stamped(msg, stamp_ns)
    msg.header.frame_id = frame
    msg.wrench.force.z = force
    ours = WrenchEncoder(frame).encode(stamp_ns, force)
    assert deserialize_message(ours, WrenchStamped) == msg and len(ours) == len(serialize_message(msg))


@given(name=NAMES, stamp_ns=STAMPS, values=st.tuples(FLOATS, FLOATS, FLOATS))
def test_joint_state_bytes_equal_rclpys(name: str, stamp_ns: int, values: tuple[float, float, float]) -> None:
    msg = JointState()
    _stamped(msg, stamp_ns)
    msg.name = [name]
    msg.position, msg.velocity, msg.effort = [values[0]], [values[1]], [values[2]]
    ours = JointStateEncoder(name).encode(stamp_ns, *values)
    assert deserialize_message(ours, JointState) == msg and len(ours) == len(serialize_message(msg))


@given(stamp_ns=STAMPS)
def test_clock_bytes_equal_rclpys(stamp_ns: int) -> None:
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = divmod(stamp_ns, 10**9)
    ours = ClockEncoder().encode(stamp_ns)
    assert deserialize_message(ours, Clock) == msg and ours == serialize_message(msg)


def test_one_encoder_serves_many_samples_without_leaking_the_last() -> None:
    encoder = WrenchEncoder('ft_sensor')
    first = encoder.encode(1_000_000, 0.25)
    encoder.encode(2_000_000, 0.5)
    assert first == WrenchEncoder('ft_sensor').encode(1_000_000, 0.25)
