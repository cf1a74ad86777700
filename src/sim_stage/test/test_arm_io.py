"""The joint interfaces' measured joints (force_control.ros.arm_io.JointStates) over real DDS:
a joint state without the chain's joints or with a non-finite position is refused with its
reason and counted, and the positions the loop controls from stay the last good ones."""

from __future__ import annotations

import math

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

from force_control import protocol
from force_control.ros.arm_io import DATA_QOS, JointStates
from rosgraph import graph

NAMES = ('shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint')


def state(stamp_s: int, names: tuple[str, ...], positions: list[float]) -> JointState:
    msg = JointState(name=list(names), position=positions)
    msg.header.stamp.sec = stamp_s
    return msg


def test_a_joint_state_without_the_chains_joints_or_not_finite_is_refused_and_the_last_good_one_kept() -> None:
    with graph() as g:
        node = g.add(Node('joints_reader', context=g.context))
        bad: list[tuple[str, str]] = []
        joints = JointStates(node, NAMES, 'arm.base_frame', 5_000_000_000, lambda kind, why: bad.append((kind, why)))
        pub = g.probe.create_publisher(JointState, protocol.JOINT_STATES_TOPIC, DATA_QOS)
        assert g.spin_until(lambda: pub.get_subscription_count() > 0, 30.0)
        sent = [
            state(1, NAMES, [0.1, 0.2, 0.3]),  # good
            state(2, NAMES[:2], [9.0, 9.0]),  # the elbow missing
            state(3, NAMES, [9.0, math.nan, 9.0]),  # not finite
            state(4, NAMES, [9.0, 9.0]),  # a position short
            state(5, ('gripper_joint',), [9.0]),  # another device's: not ours, not a fault
        ]
        for msg in sent:
            pub.publish(msg)

        def taken() -> bool:
            joints.drain()
            return len(bad) == 3

        assert g.spin_until(taken, 10.0), bad
        g.spin_for(0.2)
        joints.drain()
    assert np.array_equal(joints.positions, [0.1, 0.2, 0.3]) and joints.stamp_ns == 1_000_000_000
    assert [kind for kind, _ in bad] == ['joint_state'] * 3
    reasons = [why for _, why in bad]
    assert reasons[0] == (
        "ignored a joint state without 'elbow_joint': expected all of shoulder_pan_joint, shoulder_lift_joint, elbow_joint"
    )
    assert (
        reasons[1] == "ignored a joint state whose position of 'shoulder_lift_joint' is nan: expected a finite number"
    )
    assert reasons[2] == "ignored a joint state whose position of 'elbow_joint' is none: expected a finite number"
