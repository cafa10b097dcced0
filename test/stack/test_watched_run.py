"""``vphmpc-run --foxglove``: a lock-step episode served live; a WebSocket client subscribes the channels the
shipped Foxglove layout shows and decodes the scan it receives into the simulator's LaserScan; the watched run is
the run an unwatched one is.
"""

from __future__ import annotations

import json
import math
import socket
from pathlib import Path

import pytest
from ackermann_msgs.msg import AckermannDriveStamped
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import LaserScan
from tf2_msgs.msg import TFMessage

from vphmpc_ros.apps.foxglove_viewer import FoxgloveViewer, layout_topics
from vphmpc_ros.apps.runner import EpisodeConfig, run_episode

pytestmark = pytest.mark.stack
ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


def test_a_lockstep_episode_served_live_reaches_a_websocket_client(tmp_path):
    port = free_port()
    shown = layout_topics(json.loads((ROOT / 'config' / 'foxglove_layout.json').read_text()))
    viewer = FoxgloveViewer(f'ws://127.0.0.1:{port}', shown).start()  # connects as soon as the runner serves
    try:
        result = run_episode(
            EpisodeConfig(scenario='empty', foxglove_port=port, log_dir=str(tmp_path), wall_timeout=240.0)
        )
    finally:
        viewer.close()
    assert result.outcome == 'reached', result.error
    unwatched = run_episode(EpisodeConfig(scenario='empty', log_dir=str(tmp_path / 'unwatched'), wall_timeout=240.0))
    # a missed lock-step deadline (a starved machine, or a viewer counted among the stack's readers) changes the run
    assert (result.missed_deadlines, unwatched.missed_deadlines) == (0, 0)
    assert (result.time, result.path_length, result.steering) == (
        unwatched.time,
        unwatched.path_length,
        unwatched.steering,
    )
    assert set(viewer.channels) >= shown
    scan = deserialize_message(viewer.first['/scan'].data, LaserScan)
    assert len(scan.ranges) == 181 and scan.header.frame_id == 'laser'  # config/sim.yaml: 181 beams over 180 deg
    assert (scan.angle_min, scan.angle_max) == pytest.approx((-math.pi / 2, math.pi / 2))
    stamp_ns = scan.header.stamp.sec * 1_000_000_000 + scan.header.stamp.nanosec
    assert viewer.first['/scan'].log_time >= stamp_ns  # stamped with the sim time of the newest clock
    frames = {
        (t.header.frame_id, t.child_frame_id)
        for t in deserialize_message(viewer.first['/tf'].data, TFMessage).transforms
    }
    assert ('odom', 'base_link') in frames
    assert deserialize_message(viewer.newest['/drive'].data, AckermannDriveStamped).header.stamp.sec > 0
    for topic in ('/odom', '/vph/histogram', '/vph/markers', '/mpc/predicted_path', '/goal_pose'):
        assert viewer.counts.get(topic, 0) > 0, (topic, viewer.counts)
