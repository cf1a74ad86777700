"""The names of the other commanders on a command topic, as the logs and /diagnostics say them."""

from __future__ import annotations

from force_control.ros.commanders import describe, unnamed

# What rmw gives for a publisher whose participant's node names have not arrived yet.
NOT_YET = '_NODE_NAMESPACE_UNKNOWN_/_NODE_NAME_UNKNOWN_'


def test_a_publisher_whose_node_is_not_yet_known_is_said_so_not_by_rmws_placeholder() -> None:
    names = [NOT_YET, '/outer_force_controller']
    assert unnamed(names)
    assert describe(names) == 'a node not yet named in the graph, /outer_force_controller'


def test_known_nodes_are_named_as_the_graph_has_them() -> None:
    names = ['/outer_force_controller', '/arm/outer_force_controller']
    assert not unnamed(names)
    assert describe(names) == '/outer_force_controller, /arm/outer_force_controller'
