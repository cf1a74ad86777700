"""The controller node's arm side: the command publisher of its interface, the joints, the URDF.

``ArmOutput`` publishes what the controller core answers on the configured command interface
(force_control.core.command): a Float64MultiArray of one joint velocity (m/s) or position (m),
or of every joint's (the joint interfaces, in the chain's order), whose label echoes the sample
it answers, or a TwistStamped stamped with that sample's stamp. The safe stop's command answers
no sample: the array is labelled ``safe_stop``; the twist is stamped 1 ns after the last
sample, which is no sample's stamp.

``JointStates`` keeps the newest measured positions of the named joints from
``/joint_states`` (raw CDR); a state without any of them is another controller's and is passed
over; one that lacks some, or whose position for one is missing or not finite, is bad input.
Under sim time a wrench waits (bounded) for the joint state of its own sample; with no joint
state at all for a timeout after the first wrench, the loop refuses to start, until a retry.

``RobotDescription`` is the URDF of the joint interfaces: a file's, read at start (a file that
cannot be read is a configuration error), or the newest ``/robot_description`` message
(transient local, as robot_state_publisher publishes it); with none within a timeout of start
(wall time) the loop refuses to start, with one line. The joint interfaces read no wrench until
the URDF is in (force_control.nodes.controller_node).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import numpy.typing as npt
from geometry_msgs.msg import TwistStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from force_control import layouts, protocol
from force_control.core.command import CommandParams
from force_control.errors import ParamsError
from force_control.ros.rclpy_internals import raw_publisher, take
from force_control.ros.wire import LabelledArrayEncoder, TwistEncoder, WireError
from force_control.ros.wire_read import MessageReader, decode_joint_states

FloatArray = npt.NDArray[np.float64]
DATA_QOS = QoSProfile(depth=protocol.DATA_HISTORY_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
# robot_state_publisher's: the latest description, kept for late joiners.
DESCRIPTION_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
SAFE_STOP_LABEL = 'safe_stop'
# Under sim time, how long a wrench waits for an input of its own sample (wall s): a lockstep
# stage publishes the joint state first, but on another topic; a task node answers the
# sample's /clock with its desired force (force_control.ros.desired_wrench).
SAMPLE_INPUT_WAIT_S = 0.5


class ArmOutput:
    """The command publisher of one interface (a joint interface's size set by :meth:`resize`)."""

    def __init__(self, node: Node, params: CommandParams) -> None:
        self.topic = protocol.COMMAND_TOPICS[params.interface]
        self._twist = TwistEncoder(params.twist_frame_id, params.twist_axis) if params.interface == 'twist' else None
        self._array = LabelledArrayEncoder(1)
        kind = TwistStamped if self._twist is not None else Float64MultiArray
        self.publisher = node.create_publisher(kind, self.topic, DATA_QOS)
        self._publish = raw_publisher(self.publisher)

    def resize(self, joints: int) -> None:
        """Commands of ``joints`` values from now on (the joint interfaces, once the chain is known)."""
        self._array = LabelledArrayEncoder(joints)

    def send(self, stamp_ns: int, command: float, joints: FloatArray | None = None) -> None:
        """The answer to the sample stamped ``stamp_ns`` (ns): m/s, or m for a position; or the
        joint interfaces' ``joints``."""
        if self._twist is not None:
            # With the kinematics (twist.follow_targets): the whole twist; else the speed along the axis.
            twist = self._twist
            self._publish(twist.encode(stamp_ns, command) if joints is None else twist.encode_twist(stamp_ns, joints))
        else:
            self._publish(self._array.encode(protocol.sample_echo(stamp_ns), [command] if joints is None else joints))

    def send_stop(self, command: float, last_stamp_ns: int, joints: FloatArray | None = None) -> None:
        """The safe stop's command (zero velocity, or the held position; or ``joints``), answering no sample."""
        if self._twist is not None:
            self._publish(self._twist.encode(last_stamp_ns + 1, command))
        else:
            self._publish(self._array.encode(SAFE_STOP_LABEL, [command] if joints is None else joints))


class _Awaited:
    """An input the loop cannot start without: after a timeout from the first wrench, a refusal.

    The timeout is wall time (the monotonic clock), not the node's: under sim time a lockstep
    arm's clock stands still until the loop answers, which it cannot."""

    def __init__(self, node: Node, timeout_ns: int) -> None:
        self._logger = node.get_logger()
        self._timeout_ns = timeout_ns
        self._first_wrench_ns: int | None = None  # the clock when the first wrench came
        self.refusal = ''  # why the loop refused to start, until retry()

    def waited(self, refusal: str) -> None:
        """A wrench came while the input had not: refuse (``refusal``, logged once) after the timeout."""
        if self.refusal:
            return
        now_ns = time.monotonic_ns()
        if self._first_wrench_ns is None:
            self._first_wrench_ns = now_ns
        elif now_ns - self._first_wrench_ns > self._timeout_ns:
            self.refusal = refusal
            self._logger.error(refusal)

    def refuse(self, refusal: str) -> None:
        """Refuse now (the input came, but cannot be used, or it never came)."""
        if refusal != self.refusal:
            self.refusal = refusal
            self._logger.error(refusal)

    def retry(self) -> None:
        """Wait for the input again after a refusal (~/reset)."""
        self.refusal = ''
        self._first_wrench_ns = None


class JointStates(_Awaited):
    """The newest measured positions of ``names`` (rad or m), from ``/joint_states``.

    ``source``: what names the joints, for the refusal's line (a parameter)."""

    def __init__(
        self,
        node: Node,
        names: tuple[str, ...],
        source: str,
        timeout_ns: int,
        on_bad: Callable[[str, str], None],
    ) -> None:
        super().__init__(node, timeout_ns)
        self.names = names
        self._source = source
        self._on_bad = on_bad
        self.positions: FloatArray = np.full(len(names), math.nan)
        self.stamp_ns: int | None = None
        self._reader = MessageReader(layouts.JOINT_STATE)
        # Called with the stamp of each newer joint state of ``names`` taken (a task node on sim time).
        self.on_sample: Callable[[int], None] | None = None
        # Under sim time a lockstep stage publishes sample n's joint state before its wrench, and
        # the wrench must be controlled from that state: reliable, like the wrench.
        self._sub = node.create_subscription(
            JointState, protocol.JOINT_STATES_TOPIC, self._on_state, DATA_QOS, raw=True
        )

    def expect(self, names: tuple[str, ...]) -> None:
        """Follow ``names`` from now on (the joint interfaces, once the chain is known)."""
        self.names = names
        self.positions = np.full(len(names), math.nan)
        self.stamp_ns = None

    def for_sample(self, stamp_ns: int, sim_time: bool) -> FloatArray | None:
        """The joint positions to control the sample stamped ``stamp_ns`` from, or None: the
        loop does not run (no joint state yet, or it refused to start)."""
        self.drain()
        # Under sim time, wait for this sample's own joint state - once the joints have been heard.
        if sim_time and self.stamp_ns is not None and self.stamp_ns < stamp_ns:
            deadline = time.monotonic() + SAMPLE_INPUT_WAIT_S
            while self.stamp_ns < stamp_ns and time.monotonic() < deadline:
                time.sleep(2e-5)
                self.drain()
        if self.refusal:
            return None
        if self.stamp_ns is not None:
            return self.positions
        joints = ', '.join(repr(name) for name in self.names)
        self.waited(
            f'no joint state for {joints} ({self._source}) on /{protocol.JOINT_STATES_TOPIC} within '
            f'{self._timeout_ns / 1e9:g} s (position.joint_state_timeout_s): the loop is not running (~/reset retries)',
        )
        return None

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
        names = self.names
        if not names:
            return  # the joints are not known yet
        found = [state.names.index(name) if name in state.names else -1 for name in names]
        if max(found) < 0:
            return  # another arm's or joint's (an arm may publish several joint states)
        if min(found) < 0:
            missing = ', '.join(repr(name) for name, index in zip(names, found, strict=True) if index < 0)
            self._on_bad('joint_state', f'ignored a joint state without {missing}: expected all of {", ".join(names)}')
            return
        positions = state.positions
        for name, index in zip(names, found, strict=True):
            if index >= len(positions) or not math.isfinite(positions[index]):
                value = positions[index] if index < len(positions) else 'none'
                self._on_bad(
                    'joint_state',
                    f'ignored a joint state whose position of {name!r} is {value}: expected a finite number',
                )
                return
        if self.stamp_ns is not None and state.stamp_ns < self.stamp_ns:
            return  # an older one, behind a newer
        self.positions = np.array([positions[index] for index in found])
        newer = state.stamp_ns != self.stamp_ns
        self.stamp_ns = state.stamp_ns
        if newer and self.on_sample is not None:
            self.on_sample(state.stamp_ns)


class RobotDescription(_Awaited):
    """The URDF of the arm: ``path``'s (read now), or the newest /robot_description's.

    ``on_urdf(text)`` is called with each one that comes (once, for a file). With none within
    ``timeout_ns`` of start (wall time: a lockstep arm's clock waits for the loop), the loop
    refuses to start, in one line."""

    def __init__(self, node: Node, path: str, timeout_ns: int, on_urdf: Callable[[str], None]) -> None:
        super().__init__(node, timeout_ns)
        self._on_urdf = on_urdf
        self.urdf = ''
        self.source = path or protocol.ROBOT_DESCRIPTION_TOPIC
        if path:
            try:
                self.urdf = Path(path).read_text(encoding='utf-8')
            except (OSError, UnicodeDecodeError) as exc:
                msg = f'arm.robot_description_file = {path!r} cannot be read ({exc}); accepted: a URDF file'
                raise ParamsError(msg) from None
            return
        topic = protocol.ROBOT_DESCRIPTION_TOPIC
        self._sub = node.create_subscription(String, topic, self._on_message, DESCRIPTION_QOS)
        self._timer = node.create_timer(timeout_ns / 1e9, self._expired, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def start(self) -> None:
        """Hand over a file's URDF (the topic's come by themselves)."""
        if self.urdf:
            self._on_urdf(self.urdf)

    def _expired(self) -> None:
        self._timer.cancel()
        if not self.urdf:
            self.refuse(
                f'no robot description on {protocol.ROBOT_DESCRIPTION_TOPIC} within {self._timeout_ns / 1e9:g} s '
                '(arm.robot_description_timeout_s; robot_state_publisher publishes it, or set '
                'arm.robot_description_file): the loop is not running; it starts when a description comes'
            )

    def _on_message(self, message: String) -> None:
        self.urdf = message.data
        self.retry()
        self._on_urdf(message.data)
