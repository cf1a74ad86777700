"""Who else commands the arm: the other publishers on a command topic, from the ROS graph.

Two commanders on one arm fight: each corrects the other's motion as a force error (two
controllers on one domain took the force error from 0.5 mN to 0.17 N, and nothing said so).
The controller stops when another appears; the stage reports how many it follows.
"""

from __future__ import annotations

from rclpy.node import Node

# How often the controller looks (s): a graph query is cheap, a fight must end within a moment.
COMMANDER_CHECK_S = 0.2
# What rmw reports for an endpoint whose participant's node names have not arrived yet: the
# publisher is seen a moment before its node is known.
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'


def unnamed(names: list[str]) -> bool:
    """Some of ``names`` (publisher_names) are of nodes the graph does not know by name yet."""
    return any(UNKNOWN_NODE in name for name in names)


def describe(names: list[str]) -> str:
    """``names`` for a log line, a not yet known one said as such."""
    return ', '.join('a node not yet named in the graph' if UNKNOWN_NODE in name else name for name in names)


def publisher_names(node: Node, topic: str) -> list[str]:
    """The fully qualified node name of each publisher on ``topic`` (resolved), one per publisher."""
    return [f'{info.node_namespace.rstrip("/")}/{info.node_name}' for info in node.get_publishers_info_by_topic(topic)]


def other_commanders(node: Node, topic: str) -> list[str]:
    """The publishers on ``topic`` besides ``node``'s own one: their nodes' names.

    Counted, not only named: a second node of the same name (two controllers started alike)
    is another commander as much as any."""
    names = publisher_names(node, topic)
    own = node.get_fully_qualified_name()
    if own in names:
        names.remove(own)
    return names
