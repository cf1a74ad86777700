"""The controller node's arm side: the command publisher of its interface, and the joint position.

``ArmOutput`` publishes what the controller core answers on the configured command interface
(force_control.core.command): a Float64MultiArray of one joint velocity (m/s) or position (m)
whose label echoes the sample it answers, or a TwistStamped stamped with that sample's stamp.
The safe stop's command answers no sample: the array is labelled ``safe_stop``; the twist is
stamped 1 ns after the last sample, which is no sample's stamp.

``JointPosition`` keeps the newest measured position of one named joint from
``/joint_states`` (raw CDR); a state without that joint is another controller's and is passed
over; one whose position for it is missing or not finite is bad input. Under sim time a wrench
waits (bounded) for the joint state of its own sample; with no joint state at all for a
timeout after the first wrench, the position interface refuses to start, until a retry.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from geometry_msgs.msg import TwistStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from force_control import layouts, protocol
from force_control.core.command import CommandParams
from force_control.ros.rclpy_internals import raw_publisher, take
from force_control.ros.wire import LabelledArrayEncoder, TwistEncoder, WireError
from force_control.ros.wire_read import MessageReader, decode_joint_states

DATA_QOS = QoSProfile(depth=protocol.DATA_HISTORY_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
SAFE_STOP_LABEL = 'safe_stop'
# Under sim time, how long a wrench waits for an input of its own sample (wall s): a lockstep
# stage publishes the joint state first, but on another topic; a task node answers the
# sample's /clock with its desired force (force_control.ros.desired_wrench).
SAMPLE_INPUT_WAIT_S = 0.5


class ArmOutput:
    """The command publisher of one interface."""

    def __init__(self, node: Node, params: CommandParams) -> None:
        self.topic = protocol.COMMAND_TOPICS[params.interface]
        self._twist = TwistEncoder(params.twist_frame_id, params.twist_axis) if params.interface == 'twist' else None
        self._array = LabelledArrayEncoder(1)
        kind = TwistStamped if self._twist is not None else Float64MultiArray
        self.publisher = node.create_publisher(kind, self.topic, DATA_QOS)
        self._publish = raw_publisher(self.publisher)

    def send(self, stamp_ns: int, command: float) -> None:
        """The answer to the sample stamped ``stamp_ns`` (ns): m/s, or m for a position."""
        if self._twist is not None:
            self._publish(self._twist.encode(stamp_ns, command))
        else:
            self._publish(self._array.encode(protocol.sample_echo(stamp_ns), [command]))

    def send_stop(self, command: float, last_stamp_ns: int) -> None:
        """The safe stop's command (zero velocity, or the held position), answering no sample."""
        if self._twist is not None:
            self._publish(self._twist.encode(last_stamp_ns + 1, command))
        else:
            self._publish(self._array.encode(SAFE_STOP_LABEL, [command]))


class JointPosition:
    """The newest measured position of ``joint_name`` (m), from ``/joint_states``."""

    def __init__(self, node: Node, joint_name: str, timeout_ns: int, on_bad: Callable[[str, str], None]) -> None:
        self.joint_name = joint_name
        self._timeout_ns = timeout_ns
        self._on_bad = on_bad
        self._logger = node.get_logger()
        self.position_m = math.nan
        self.stamp_ns: int | None = None
        self._first_wrench_ns: int | None = None  # the clock when the first wrench came
        self.refusal = ''  # why the loop refused to start, until retry()
        self._reader = MessageReader(layouts.JOINT_STATE)
        # Under sim time a lockstep stage publishes sample n's joint state before its wrench, and
        # the wrench must be controlled from that state: reliable, like the wrench.
        self._sub = node.create_subscription(
            JointState, protocol.JOINT_STATES_TOPIC, self._on_state, DATA_QOS, raw=True
        )

    def for_sample(self, stamp_ns: int, sim_time: bool, now_ns: int) -> float:
        """The joint position to control the sample stamped ``stamp_ns`` from (m), or NaN: the
        loop does not run (no joint state yet, or it refused to start)."""
        self.drain()
        # Under sim time, wait for this sample's own joint state - once the joint has been heard.
        if sim_time and self.stamp_ns is not None and self.stamp_ns < stamp_ns:
            deadline = time.monotonic() + SAMPLE_INPUT_WAIT_S
            while self.stamp_ns < stamp_ns and time.monotonic() < deadline:
                time.sleep(2e-5)
                self.drain()
        if self.refusal:
            return math.nan
        if self.stamp_ns is not None:
            return self.position_m
        if self._first_wrench_ns is None:
            self._first_wrench_ns = now_ns
        elif now_ns - self._first_wrench_ns > self._timeout_ns:
            self.refusal = (
                f'no joint state for {self.joint_name!r} (position.joint_name) on /{protocol.JOINT_STATES_TOPIC} '
                f'within {self._timeout_ns / 1e9:g} s (position.joint_state_timeout_s): '
                'the position interface cannot start; the loop is not running (~/reset retries)'
            )
            self._logger.error(self.refusal)
        return math.nan

    def retry(self) -> None:
        """Wait for a joint state again after a refusal (~/reset)."""
        self.refusal = ''
        self._first_wrench_ns = None

    def drain(self) -> None:
        """Take every joint state waiting now (before a wrench sample is served)."""
        while (taken := take(self._sub, raw=True)) is not None:
            self._on_state(bytes(taken[0]))

    def _on_state(self, data: bytes) -> None:
        try:
            state = decode_joint_states(data, self._reader)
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
