"""The recorder's proof that a topic's publishing nodes have matched its reader on their side.

A publishing node proves the match by answering a request made after the reader; one that
cannot answer (no parameter services) never proves it, and a supervisor's release waits.
"""

from __future__ import annotations

from pathlib import Path

from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rclpy.parameter import Parameter

from force_control_bags.recorder_node import BagRecorder
from force_control_bags.recorder_status import unmatched_topics
from rosgraph import RELIABLE, graph

TOPIC = '/proof_topic'


def test_a_publishing_node_proves_its_match_by_answering_and_one_that_cannot_never_does(tmp_path: Path) -> None:
    with graph() as g:
        answering = g.add(Node('answering', context=g.context))
        silent = g.add(Node('silent', context=g.context, start_parameter_services=False))
        publishers = [n.create_publisher(WrenchStamped, TOPIC, RELIABLE) for n in (answering, silent)]
        recorder = g.add(
            BagRecorder(
                context=g.context,
                parameter_overrides=[
                    Parameter('output_dir', value=str(tmp_path)),
                    Parameter('topics', value=TOPIC),
                    Parameter('record_parameters', value=False),
                    Parameter('discovery_period_s', value=0.05),
                ],
            )
        )
        try:
            assert g.spin_until(lambda: recorder.matched_publishers().get(TOPIC) == 2, 30.0)
            assert g.spin_until(lambda: recorder.proven_nodes()[TOPIC] == 1, 30.0), 'the answering node proves it'
            g.spin_for(1.0)
            assert recorder.proven_nodes()[TOPIC] == 1, 'the silent one does not'
            status = {'matched_publishers': recorder.matched_publishers(), 'proven_nodes': recorder.proven_nodes()}
            assert unmatched_topics(status, {TOPIC: 2}) == [], 'both matched on the recorder side'
            assert unmatched_topics(status, {TOPIC: 2}, {TOPIC: 2}) == [TOPIC], 'not proven by both'
            assert unmatched_topics(status, {TOPIC: 2}, {TOPIC: 1}) == []
        finally:
            recorder.close()
            for node, publisher in zip((answering, silent), publishers, strict=True):
                node.destroy_publisher(publisher)
