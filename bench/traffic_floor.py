"""One process of the loop's traffic floor: a node's publishes and takes, and nothing else.

    .venv/bin/python bench/traffic_floor.py stage|controller|recorder [--no-truth] [--receive-priority P]

``stage`` publishes, every millisecond of a steady timer, the bytes of a one-joint
/joint_states, a wrench and (unless --no-truth) a ground-truth message, and takes the commands;
``controller`` answers each wrench with a command and a state, and takes the joint states;
``recorder`` takes all five topics. The bytes are real messages of the graph's sizes (the
nodes' own encoders), published raw with the nodes' QoS, and the processes spin as the nodes
do (force_control.ros.loop: the hot loop), so a node's CPU over its role's is what the law,
the model, the bag and the bookkeeping add to the middleware's floor
(bench/realtime_loop.py runs the three side by side in the same run as the graph).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from geometry_msgs.msg import WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from force_control import protocol
from force_control.ros.loop import run_node
from force_control.ros.rclpy_internals import raw_publisher
from force_control.ros.scheduling import SCHEDULING_PARAMS, schedule_process
from force_control.ros.usage import NodeUsage
from force_control.ros.wire import (
    ControllerStateEncoder,
    JointStateEncoder,
    LabelledArrayEncoder,
    StageTruthEncoder,
    WrenchEncoder,
)
from force_control_msgs.msg import ControllerState, StageTruth

QOS = QoSProfile(depth=protocol.DATA_HISTORY_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
TRUTH_TOPIC = '/sim_stage/ground_truth'
STATE_TOPIC = '/outer_force_controller/state'
ROLES = ('stage', 'controller', 'recorder')
SCHEDULED = ('stage', 'controller')  # the roles whose nodes raise their receive threads (the recorder does not)
RECEIVE_PRIORITY = next(p.default for p in SCHEDULING_PARAMS if p.name == 'receive_priority')


class FloorNode(Node):
    """The traffic of one node of the loop (see the module docstring)."""

    def __init__(self, role: str, truth: bool, receive_priority: int = RECEIVE_PRIORITY) -> None:
        super().__init__(f'floor_{role}')
        self.taken = 0
        if role in SCHEDULED:
            schedule_process(0, -1, receive_priority)
        stamp = 1_000_000_000
        wrench = WrenchEncoder('ft_sensor').encode(stamp, 0.3)
        joints = JointStateEncoder('stage_joint').encode(stamp, 0.001, 0.0, 0.0)
        truth_bytes = StageTruthEncoder('ft_sensor').encode(stamp, 0.3, 0.001, 0.0, 0.0, 86.9)
        command = LabelledArrayEncoder(1).encode(protocol.sample_echo(stamp), [0.0])  # a sample's answer
        state = ControllerStateEncoder('ft_sensor').encode(stamp, [0.0] * len(protocol.STATE_FIELDS))
        take = self._take
        if role == 'stage':
            publish_joints = raw_publisher(self.create_publisher(JointState, protocol.JOINT_STATES_TOPIC, QOS))
            publish_wrench = raw_publisher(self.create_publisher(WrenchStamped, protocol.WRENCH_TOPIC, QOS))
            truth_pub = self.create_publisher(StageTruth, TRUTH_TOPIC, QOS) if truth else None
            publish_truth = None if truth_pub is None else raw_publisher(truth_pub)

            def tick() -> None:
                publish_joints(joints)
                publish_wrench(wrench)
                if publish_truth is not None:
                    publish_truth(truth_bytes)

            self.create_subscription(Float64MultiArray, protocol.COMMAND_TOPIC, take, QOS, raw=True)
            self.create_timer(1e-3, tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        elif role == 'controller':
            publish_command = raw_publisher(self.create_publisher(Float64MultiArray, protocol.COMMAND_TOPIC, QOS))
            publish_state = raw_publisher(self.create_publisher(ControllerState, STATE_TOPIC, QOS))

            def answer(_data: bytes) -> None:
                publish_command(command)
                publish_state(state)

            self.create_subscription(WrenchStamped, protocol.WRENCH_TOPIC, answer, QOS, raw=True)
            self.create_subscription(JointState, protocol.JOINT_STATES_TOPIC, take, QOS, raw=True)
        else:
            for kind, topic in (
                (WrenchStamped, protocol.WRENCH_TOPIC),
                (JointState, protocol.JOINT_STATES_TOPIC),
                (StageTruth, TRUTH_TOPIC),
                (Float64MultiArray, protocol.COMMAND_TOPIC),
                (ControllerState, STATE_TOPIC),
            ):
                self.create_subscription(kind, f'/{topic.lstrip("/")}', take, QOS, raw=True)

    def _take(self, _data: Any) -> None:
        self.taken += 1


def main() -> None:
    parser = argparse.ArgumentParser(description="One process of the loop's traffic floor (see the module docstring).")
    parser.add_argument('role', choices=ROLES)
    parser.add_argument('--no-truth', action='store_true', help='the stage publishes no ground truth')
    parser.add_argument(
        '--receive-priority',
        type=int,
        default=RECEIVE_PRIORITY,
        help=f"SCHED_FIFO priority of the stage's and the controller's receive threads, as the nodes' "
        f'receive_priority (default {RECEIVE_PRIORITY}; 0: the normal scheduler)',
    )
    args = parser.parse_args()
    usage = NodeUsage(f'floor_{args.role}', 'bench', f"the loop's traffic floor: {args.role}", ())
    run_node(lambda: FloorNode(args.role, not args.no_truth, args.receive_priority), usage, [sys.argv[0]])


if __name__ == '__main__':
    main()
