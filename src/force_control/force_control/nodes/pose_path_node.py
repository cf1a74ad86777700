"""pose_path: a task node that streams a path on the surface to the controller's ~/target_pose.

It reads the arm's URDF (/robot_description, or a file) and /joint_states, waits until the
controller's ~/state has said for ``settle_s``, unbroken, that it is in contact, takes the tool
frame's pose then as the path's start, and streams the path (force_control.core.paths: a line,
a circle, a raster, at a speed) as a target pose and its velocity at ``rate_hz``, the start's
orientation held. The path's clock runs only while the controller is in contact and not
stopped: a contact lost (the controller holds and approaches again) or a safe stop pauses it,
so the target does not run away from the tool; and it advances at most two periods a tick, so
a late tick slows the path instead of making the target jump. At the path's end it holds the
end (its last target, velocity zero) and says so. A real arm's user streams from MoveIt or a
CAM program instead, onto the same two topics.

Under sim time (a lockstep graph) it ticks on the samples instead of a timer: on each sample's
joint state, when a period is due (force_control.core.paths.PathStream.due), after the
controller's state for the sample before (bounded), stamped with the sample's time; and after
each sample it says so on ``<controller>/target_sync`` (force_control_msgs/TaskSync), which the
controller waits for. So a lockstep run is the same every time, and the offline twin's.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from force_control import protocol
from force_control.core.chain import Chain, ChainError
from force_control.core.laws import FLAG_CONTACT
from force_control.core.motion import quaternion_of
from force_control.errors import ParamsError
from force_control.pose_path_params import POSE_PATH, POSE_PATH_NODE, POSE_PATH_PARAMS
from force_control.ros.arm_io import DATA_QOS, DESCRIPTION_QOS, SAMPLE_INPUT_WAIT_S, JointStates
from force_control.ros.diagnostics import IgnoredInput
from force_control.ros.loop import run_node
from force_control.ros.motion_input import SYNC_QOS, TARGET_QOS
from force_control.ros.parameters import declare
from force_control.ros.rclpy_internals import take
from force_control.ros.stamps import ns_of, to_time
from force_control.ros.usage import NodeUsage
from force_control_msgs.msg import ControllerState, TaskSync

STATE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)


class PosePath(Node):
    """Streams the configured path from the tool's pose once the controller's contact has settled."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(POSE_PATH_NODE, **kwargs)
        config = POSE_PATH.build(declare(self, POSE_PATH_PARAMS))
        self._config = config
        self._ignored = IgnoredInput(self)
        self._chain: Chain | None = None
        self._joints = JointStates(
            self, (), 'the chain from base_frame to tool_frame', config.timeout_ns, self._ignored.warn
        )
        controller = '/' + config.controller.strip('/')
        self._pose_pub = self.create_publisher(PoseStamped, f'{controller}/target_pose', TARGET_QOS)
        self._twist_pub = self.create_publisher(TwistStamped, f'{controller}/target_twist', TARGET_QOS)
        # Under sim time every state counts (reliable, as the controller writes it); in real
        # time the newest does.
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self._state_sub = self.create_subscription(
            ControllerState, f'{controller}/state', self._on_state, DATA_QOS if self._sim_time else STATE_QOS
        )
        # Under sim time: the newest state's stamp, how many came, that count when a wait for one
        # last timed out; the sample before; the newest target's stamp (0: none).
        self._state_ns = -1
        self._states = 0
        self._timed_out_at: int | None = None
        self._sample_ns: int | None = None
        self._target_ns = 0
        self._sync = TaskSync()
        sync_topic = f'{controller}/target_sync'
        self._sync_pub = self.create_publisher(TaskSync, sync_topic, SYNC_QOS) if self._sim_time else None
        path = config.path
        self._stream = config.stream()
        self._failed = False
        if config.robot_description_file:
            try:
                self._on_urdf(Path(config.robot_description_file).read_text(encoding='utf-8'))
            except (OSError, UnicodeDecodeError) as exc:
                msg = f'robot_description_file = {config.robot_description_file!r} cannot be read ({exc})'
                raise ParamsError(msg) from None
        else:
            self.create_subscription(String, protocol.ROBOT_DESCRIPTION_TOPIC, self._on_description, DESCRIPTION_QOS)
        if self._sim_time:
            self._joints.on_sample = self._on_sample
        else:
            self.create_timer(1.0 / config.rate_hz, self._tick)
        self.get_logger().info(
            f'a {path.shape} at {path.speed_m_per_s:g} m/s ({path.cycles or "endless"} cycle(s)), streamed at '
            f'{config.rate_hz:g} Hz to {controller}/target_pose once {controller} '
            f'has been in contact for {config.settle_ns / 1e9:g} s'
        )

    def _on_description(self, message: String) -> None:
        self._on_urdf(message.data)

    def _on_urdf(self, urdf: str) -> None:
        if self._chain is not None:
            return
        config = self._config
        try:
            self._chain = Chain(urdf, config.base_frame, config.tool_frame)
        except ChainError as exc:
            self._fail(f'{exc}: nothing is streamed')
            return
        self._joints.expect(self._chain.joint_names)

    def _on_state(self, state: ControllerState) -> None:
        stamp = ns_of(state.header.stamp)
        now_ns = stamp if self._sim_time else self.get_clock().now().nanoseconds
        self._state_ns = max(self._state_ns, stamp)
        self._states += 1
        self._stream.controller_state(now_ns, bool(state.flags & FLAG_CONTACT), state.stop != 0)

    def _fail(self, said: str) -> None:
        if not self._failed:
            self.get_logger().error(said)
        self._failed = True

    def _tick(self) -> None:
        """Real time: the timer's tick."""
        self._joints.drain()
        self._stream_at(self.get_clock().now().nanoseconds)

    def _on_sample(self, sample_ns: int) -> None:
        """Sim time: the joint state of the sample stamped ``sample_ns`` is in."""
        before, self._sample_ns = self._sample_ns, sample_ns
        if self._stream.due(sample_ns):
            if before is not None:
                self._await_state(before)
            self._stream_at(sample_ns)
        sync = self._sync
        sync.header.stamp, sync.target_stamp = to_time(sample_ns), to_time(self._target_ns)
        assert self._sync_pub is not None
        self._sync_pub.publish(sync)

    def _await_state(self, stamp: int) -> None:
        """Sim time: wait (at most SAMPLE_INPUT_WAIT_S) for the controller's state stamped
        ``stamp``, once it has been heard - none comes for a sample the sensor dropped."""
        if not self._states or self._timed_out_at == self._states:
            return
        deadline = time.monotonic() + SAMPLE_INPUT_WAIT_S
        while True:
            while (taken := take(self._state_sub, False)) is not None:
                self._on_state(taken[0])
            if self._state_ns >= stamp:
                return
            if time.monotonic() > deadline:
                self._timed_out_at = self._states
                return
            time.sleep(2e-5)

    def _stream_at(self, now_ns: int) -> None:
        """Tick the stream at ``now_ns`` and publish its target, stamped so."""
        if self._chain is None or self._failed or self._joints.stamp_ns is None:
            return
        stream = self._stream
        target = stream.tick(now_ns, self._chain, self._joints.positions)
        for level, said in stream.notices:
            (self.get_logger().error if level == 'error' else self.get_logger().info)(said)
        stream.notices.clear()
        if target is None:
            return
        position, rotation, velocity = target
        config = self._config
        pose = PoseStamped()
        pose.header.stamp = to_time(now_ns)
        pose.header.frame_id = config.base_frame
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(v) for v in position)
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = quaternion_of(rotation)
        twist = TwistStamped()
        twist.header = pose.header
        twist.twist.linear.x, twist.twist.linear.y, twist.twist.linear.z = (float(v) for v in velocity)
        self._pose_pub.publish(pose)
        self._twist_pub.publish(twist)
        self._target_ns = now_ns


USAGE = NodeUsage(
    executable=POSE_PATH_NODE,
    package='force_control',
    summary=(
        "A task node: streams a path on the surface (a line, a circle, a raster) to the controller's\n"
        "~/target_pose and ~/target_twist, from the tool frame's pose once the controller has been in\n"
        'contact for settle_s; the path pauses while the controller is out of contact or stopped, and\n'
        'its end is held.'
    ),
    topics=(
        ('subscribes', protocol.ROBOT_DESCRIPTION_TOPIC, 'std_msgs/String, transient local'),
        ('subscribes', protocol.JOINT_STATES_TOPIC, 'sensor_msgs/JointState'),
        ('subscribes', '<controller>/state', 'force_control_msgs/ControllerState'),
        ('publishes', '<controller>/target_pose', 'geometry_msgs/PoseStamped in base_frame'),
        ('publishes', '<controller>/target_twist', 'geometry_msgs/TwistStamped in base_frame'),
        ('publishes', '<controller>/target_sync', 'force_control_msgs/TaskSync, under sim time only'),
    ),
    example=f'{POSE_PATH_NODE} --ros-args -p path.shape:=circle -p path.radius_m:=0.03 -p path.speed_m_per_s:=0.02',
)


def main(args: Sequence[str] | None = None) -> None:
    run_node(PosePath, USAGE, args)


if __name__ == '__main__':
    main()
