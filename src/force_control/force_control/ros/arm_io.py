"""The controller node's arm side: the command publisher of its interface, and the joint position.

``ArmOutput`` publishes what the controller core answers on the configured command interface
(force_control.core.command): a Float64MultiArray of one joint velocity (m/s) or position (m)
whose label echoes the sample it answers, or a TwistStamped stamped with that sample's stamp.
The safe stop's command answers no sample: the array is labelled ``safe_stop``; the twist is
stamped 1 ns after the last sample, which is no sample's stamp.

``JointPosition`` keeps the newest measured position of one named joint from
``/joint_states`` (raw CDR); a state without that joint is another controller's and is passed
over; one whose position for it is missing or not finite is bad input.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from geometry_msgs.msg import TwistStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from force_control import protocol
from force_control.core.command import CommandParams
from force_control.ros.rclpy_internals import take
from force_control.ros.wire import TwistEncoder, WireError, decode_joint_states, encode_float64_array

DATA_QOS = QoSProfile(depth=protocol.DATA_HISTORY_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
SAFE_STOP_LABEL = 'safe_stop'


class ArmOutput:
    """The command publisher of one interface."""

    def __init__(self, node: Node, params: CommandParams, twist_frame_id: str) -> None:
        self.topic = protocol.COMMAND_TOPICS[params.interface]
        self._twist = TwistEncoder(twist_frame_id, params.twist_axis) if params.interface == 'twist' else None
        kind = TwistStamped if self._twist is not None else Float64MultiArray
        self._pub = node.create_publisher(kind, self.topic, DATA_QOS)

    def send(self, stamp_ns: int, command: float) -> None:
        """The answer to the sample stamped ``stamp_ns`` (ns): m/s, or m for a position."""
        if self._twist is not None:
            self._pub.publish(self._twist.encode(stamp_ns, command))
        else:
            self._pub.publish(encode_float64_array(protocol.sample_echo(stamp_ns), [command]))

    def send_stop(self, command: float, last_stamp_ns: int) -> None:
        """The safe stop's command (zero velocity, or the held position), answering no sample."""
        if self._twist is not None:
            self._pub.publish(self._twist.encode(last_stamp_ns + 1, command))
        else:
            self._pub.publish(encode_float64_array(SAFE_STOP_LABEL, [command]))


class JointPosition:
    """The newest measured position of ``joint_name`` (m), from ``/joint_states``."""

    def __init__(self, node: Node, joint_name: str, on_bad: Callable[[str, str], None]) -> None:
        self.joint_name = joint_name
        self._on_bad = on_bad
        self.position_m = math.nan
        self.stamp_ns: int | None = None
        # Under sim time a lockstep stage publishes sample n's joint state before its wrench, and
        # the wrench must be controlled from that state: reliable, like the wrench.
        self._sub = node.create_subscription(
            JointState, protocol.JOINT_STATES_TOPIC, self._on_state, DATA_QOS, raw=True
        )

    def drain(self) -> None:
        """Take every joint state waiting now (before a wrench sample is served)."""
        while (taken := take(self._sub, raw=True)) is not None:
            self._on_state(bytes(taken[0]))

    def _on_state(self, data: bytes) -> None:
        try:
            state = decode_joint_states(data)
        except WireError as exc:
            self._on_bad('joint_state', f'ignored a joint state: {exc}')
            return
        if self.joint_name not in state.names:
            return  # another joint's (an arm may publish several joint states)
        index = state.names.index(self.joint_name)
        if index >= len(state.positions) or not math.isfinite(state.positions[index]):
            value = state.positions[index] if index < len(state.positions) else 'none'
            self._on_bad(
                'joint_state',
                f'ignored a joint state whose position of {self.joint_name!r} is {value}: expected a finite number',
            )
            return
        if self.stamp_ns is not None and state.stamp_ns < self.stamp_ns:
            return  # an older one, behind a newer
        self.position_m = state.positions[index]
        self.stamp_ns = state.stamp_ns
