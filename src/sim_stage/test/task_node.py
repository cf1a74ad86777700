"""A task node for the tests: publishes a recorded desired force on each /clock tick.

``python task_node.py FORCES.npy``: on each /clock t_n (ns, 1 ms steps) it publishes the n-th
force of the recorded array (N) as a WrenchStamped along +z in ft_sensor, stamped t_n, on
/outer_force_controller/desired_wrench - what a task node driving the controller would do.
"""

from __future__ import annotations

import sys

import numpy as np
import rclpy
from geometry_msgs.msg import WrenchStamped
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def main() -> None:
    forces = np.load(sys.argv[1])
    rclpy.init()
    node = Node('task_node')
    publisher = node.create_publisher(WrenchStamped, '/outer_force_controller/desired_wrench', RELIABLE)
    message = WrenchStamped()
    message.header.frame_id = 'ft_sensor'

    def on_clock(clock: Clock) -> None:
        n = round((clock.clock.sec * 10**9 + clock.clock.nanosec) / 1e6)
        if 0 <= n < forces.size:
            message.header.stamp = clock.clock
            message.wrench.force.z = float(forces[n])
            publisher.publish(message)

    node.create_subscription(Clock, '/clock', on_clock, RELIABLE)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
