"""The controller's motion reference from the graph: ``~/target_pose`` and ``~/target_twist``.

A task node (force_control's ``pose_path``, MoveIt, a CAM program's streamer) streams where the
sensor frame should be, in the arm's base frame, at its own rate; the joint interfaces follow
it in the five components the force law does not own (force_control.core.motion). A refused
message (another frame, not finite, a zero quaternion, a twist above the speed limit) is
logged, throttled per reason, and counted by reason on /diagnostics; a message before the
arm's description is known is ignored the same way (there is nothing to follow it with yet).

Under sim time a target is taken at its header stamp (the sample it was made for), not at its
arrival (unless it is zero: no stamp), and a sample waits (bounded) for the task node's word
on ``~/target_sync`` (force_control_msgs/TaskSync) once that stream is live: the task node has
handled the sample and sent every target for it, the newest stamped ``target_stamp``, which
the sample then waits for too. So a lockstep run with a task node (force_control's pose_path) is the same every time,
and the arm's offline twin (sim_stage.arm.offline) is that run to the bit. A wait that times
out is not repeated until the task node's next word: a dead one costs one wait.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from force_control import protocol
from force_control.core.motion import MotionTarget
from force_control.ros.arm_io import DATA_QOS, SAMPLE_INPUT_WAIT_S
from force_control.ros.rclpy_internals import take
from force_control.ros.stamps import ns_of
from force_control_msgs.msg import TaskSync

# A stream: only the newest matters, and a reliable reader held back by a lost sample would
# follow a target from the past.
TARGET_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
# The task node's word under sim time: every one is waited for (reliable, as the samples are).
SYNC_QOS = DATA_QOS


class MotionInput:
    """Subscribes the target topics of ``node`` and hands each message to the core's motion target."""

    def __init__(
        self,
        node: Node,
        target: Callable[[], MotionTarget | None],
        ignored: Callable[[str, str], None],
        sim_time: bool = False,
    ) -> None:
        self._node = node
        self._target = target  # None until the arm's chain is known
        self._ignored = ignored
        self._sim_time = sim_time
        self._pose_sub = node.create_subscription(PoseStamped, protocol.TARGET_POSE_TOPIC, self._on_pose, TARGET_QOS)
        self._twist_sub = node.create_subscription(
            TwistStamped, protocol.TARGET_TWIST_TOPIC, self._on_twist, TARGET_QOS
        )
        # Under sim time: the stamps of the newest target pose and twist heard (taken or refused),
        # the task node's newest word (the sample it handled, its newest target's stamp), how many
        # words came, and that count when a wait last timed out (no more waits until it moves).
        self._pose_ns = self._twist_ns = -1
        self._word: tuple[int, int] | None = None
        self._words = 0
        self._timed_out_at: int | None = None
        self._sync_sub = (
            node.create_subscription(TaskSync, protocol.TARGET_SYNC_TOPIC, self._on_sync, SYNC_QOS)
            if sim_time
            else None
        )

    def _now(self, stamp_ns: int) -> int:
        """When a message stamped ``stamp_ns`` counts as taken: at its stamp under sim time, at its
        arrival in real time or when it has none (zero: `ros2 topic pub` without a header)."""
        return stamp_ns if self._sim_time and stamp_ns else self._node.get_clock().now().nanoseconds

    def _motion(self, what: str) -> MotionTarget | None:
        motion = self._target()
        if motion is None:
            self._ignored(f'early {what}', f"ignored a {what}: the arm's description is not known yet")
        return motion

    def _on_pose(self, msg: PoseStamped) -> None:
        stamp = ns_of(msg.header.stamp)
        self._pose_ns = max(self._pose_ns, stamp)
        motion = self._motion('target pose')
        if motion is None:
            return
        p, q = msg.pose.position, msg.pose.orientation
        now = self._now(stamp)
        refused = motion.take_pose(now, msg.header.frame_id, (p.x, p.y, p.z), (q.x, q.y, q.z, q.w))
        if refused is not None:
            self._ignored(f'target pose {motion.last_reason}', refused)

    def _on_twist(self, msg: TwistStamped) -> None:
        stamp = ns_of(msg.header.stamp)
        self._twist_ns = max(self._twist_ns, stamp)
        motion = self._motion('target twist')
        if motion is None:
            return
        v, w = msg.twist.linear, msg.twist.angular
        now = self._now(stamp)
        refused = motion.take_twist(now, msg.header.frame_id, (v.x, v.y, v.z), (w.x, w.y, w.z))
        if refused is not None:
            self._ignored(f'target twist {motion.last_reason}', refused)

    def _on_sync(self, msg: TaskSync) -> None:
        self._word = (ns_of(msg.header.stamp), ns_of(msg.target_stamp))
        self._words += 1

    def _drain(self) -> None:
        for subscription, handle in ((self._sync_sub, self._on_sync), (self._pose_sub, self._on_pose),
                                     (self._twist_sub, self._on_twist)):  # fmt: skip
            while subscription is not None and (taken := take(subscription, False)) is not None:
                handle(taken[0])

    def _heard(self, sample_ns: int) -> bool:
        """The task node's word on the sample stamped ``sample_ns`` is in, and the targets it names."""
        self._drain()
        assert self._word is not None
        handled, target = self._word
        return handled >= sample_ns and (target == 0 or min(self._pose_ns, self._twist_ns) >= target)

    def wait_for(self, sample_ns: int) -> None:
        """Under sim time, before the sample stamped ``sample_ns``: the task node's word on it and
        its targets, once the task node has been heard (at most SAMPLE_INPUT_WAIT_S)."""
        if self._sync_sub is None:
            return
        self._drain()
        if self._word is None or self._timed_out_at == self._words:
            return
        deadline = time.monotonic() + SAMPLE_INPUT_WAIT_S
        while not self._heard(sample_ns):
            if time.monotonic() > deadline:
                self._timed_out_at = self._words
                handled, target = self._word
                self._ignored(
                    'target sync',
                    f'no word from the task node on {protocol.TARGET_SYNC_TOPIC} for the sample at '
                    f'{sample_ns / 1e9:.3f} s (its last: {handled / 1e9:.3f} s, target {target / 1e9:.3f} s) '
                    f'within {SAMPLE_INPUT_WAIT_S:g} s: controlled with the targets heard',
                )
                return
            time.sleep(2e-5)
