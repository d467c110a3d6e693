"""scripts/execute_motion.py: the goal waits for the recorder's subscriptions (a graph faster
than real time had flown its motion before the recorder took /robot_state)."""
from types import SimpleNamespace

import pytest
from script_loader import load_script


@pytest.fixture(scope='module')
def script():
    return load_script('execute_motion')


class FakeGraph:
    """The rclpy Node graph queries unrecorded_topics makes, over a dict of endpoints."""

    def __init__(self, nodes, publishers, subscribers):
        self.nodes, self.publishers, self.subscribers = nodes, publishers, subscribers

    def get_node_names(self):
        return list(self.nodes)

    def get_publishers_info_by_topic(self, topic):
        return [SimpleNamespace(node_name=n) for n in self.publishers.get(topic, [])]

    def get_subscriptions_info_by_topic(self, topic):
        return [SimpleNamespace(node_name=n) for n in self.subscribers.get(topic, [])]


def test_the_goal_waits_for_every_published_topic_the_recorder_lacks(script):
    published = {topic: ['sim_node'] for topic in script.RECORDED_BEFORE_GOAL}
    published.pop('/mpc_solution')          # a graph without the MPC: nothing to wait for
    recorded = {topic: ['recorder_node', 'wbic_node'] for topic in published}
    recorded['/robot_state'] = ['wbic_node']
    graph = FakeGraph(['sim_node', 'recorder_node', 'wbic_node'], published, recorded)
    assert script.unrecorded_topics(graph, required=False) == ['/robot_state']
    recorded['/robot_state'].append('recorder_node')
    assert script.unrecorded_topics(graph, required=True) == []


def test_a_graph_without_a_recorder_waits_only_when_one_is_required(script):
    published = {'/robot_state': ['sim_node']}
    graph = FakeGraph(['sim_node'], published, {})
    assert script.unrecorded_topics(graph, required=False) == []
    assert script.unrecorded_topics(graph, required=True) == ['/robot_state']
