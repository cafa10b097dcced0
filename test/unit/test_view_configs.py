"""The shipped views of a run, the RViz2 config and the Foxglove layout: they show the run's topics, every one of
them in the README's topic table, with the QoS its publisher offers (RViz).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import yaml

from vphmpc_ros.apps.foxglove_viewer import layout_topics
from vphmpc_ros.recording.bag_io import CONTRACT_BY_NAME

ROOT = Path(__file__).resolve().parents[2]


def readme_topic_table() -> set[str]:
    """The topics of the README's table (its rows start with a topic in backquotes)."""
    text = (ROOT / 'README.md').read_text()
    section = text.split('## Topics', 1)[1].split('\n## ', 1)[0]
    return set(re.findall(r'^\| `(/[^`]+)` \|', section, flags=re.M))


def rviz_topics(config: dict) -> list[tuple[str, dict]]:
    """(topic, its QoS settings) of every display and tool of an RViz2 config that names a topic."""
    manager = config['Visualization Manager']
    found = []
    for item in [*manager['Displays'], *manager['Tools']]:
        topic = item.get('Topic')
        if isinstance(topic, dict):
            found.append((topic['Value'], topic))
        elif isinstance(topic, str):
            found.append((topic, {}))
    return found


def test_layout_topics_finds_topics_and_the_topic_of_message_paths():
    layout = {'a': {'topics': {'/scan': {}}, 'paths': [{'value': '/drive.drive.speed'}]}, 'b': '/sim/episode.status[0]'}
    layout['c'] = '#ffffff'  # a colour, no topic
    assert layout_topics(layout) == {'/scan', '/drive', '/sim/episode'}


def test_the_foxglove_layout_shows_the_runs_topics_all_in_the_readme_table():
    layout = json.loads((ROOT / 'config' / 'foxglove_layout.json').read_text())
    topics = layout_topics(layout)
    assert topics <= readme_topic_table(), topics - readme_topic_table()
    wanted = {'/scan', '/tf', '/odom', '/vph/histogram', '/vph/markers', '/mpc/predicted_path', '/drive', '/goal_pose'}
    assert wanted <= topics
    panel_ids = set(layout['configById'])
    assert set(_leaves(layout['layout'])) == panel_ids  # every configured panel is placed, and only those
    (three_d,) = (layout['configById'][p] for p in panel_ids if p.startswith('3D!'))
    assert three_d['layers']['grid']['frameId'] == 'odom'


def _leaves(node):
    if isinstance(node, str):
        yield node
    else:
        yield from _leaves(node['first'])
        yield from _leaves(node['second'])


def test_the_rviz_config_shows_the_runs_topics_with_their_publishers_qos():
    config = yaml.safe_load((ROOT / 'config' / 'vphmpc.rviz').read_text())
    named = rviz_topics(config)
    topics = {topic for topic, _ in named}
    assert topics <= readme_topic_table(), topics - readme_topic_table()
    assert {'/scan', '/odom', '/vph/histogram', '/vph/markers', '/mpc/predicted_path', '/goal_pose'} <= topics
    manager = config['Visualization Manager']
    assert manager['Global Options']['Fixed Frame'] == 'odom'
    classes = [d['Class'].split('/')[-1] for d in manager['Displays']]
    assert classes.count('LaserScan') == 2 and {'TF', 'Odometry', 'MarkerArray', 'Path', 'Pose'} <= set(classes)
    (goal_tool,) = (t for t in manager['Tools'] if t['Class'].endswith('/SetGoal'))
    assert goal_tool['Topic']['Value'] == '/goal_pose'
    for topic, qos in named:  # a best-effort publisher needs a best-effort display; a latched goal a latched one
        spec = CONTRACT_BY_NAME[topic]
        assert qos['Reliability Policy'] == ('Reliable' if spec.qos.reliable else 'Best Effort'), topic
        assert qos['Durability Policy'] == ('Transient Local' if spec.qos.transient_local else 'Volatile'), topic
