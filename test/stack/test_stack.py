"""The whole stack over DDS: sim_node, vph_node, mpc_node and recorder_node as separate processes, in lock-step.

Episodes are run once per session through the episode runner and shared by the tests below.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader

from vphmpc_ros.apps.runner import EpisodeConfig, run_episode
from vphmpc_ros.core.vehicle import load_vehicle
from vphmpc_ros.recording.bag_io import read_messages
from vphmpc_ros.ros.conversions import stamp_to_sec
from vphmpc_sim.geometry import boxes_array, boxes_corners
from vphmpc_sim.scenario import load_scenario

pytestmark = pytest.mark.stack
MANTA = load_vehicle('manta')
SCAN_PERIOD = 0.05  # [s] laser at 20 Hz (config/sim.yaml)


@pytest.fixture(scope='module')
def episodes(tmp_path_factory):
    """Run (and cache) one episode per key: (scenario, controller, record, kill)."""
    cache = {}

    def get(scenario, controller='vphmpc', record=False, kill=None):
        key = (scenario, controller, record, tuple(sorted((kill or {}).items())))
        if key not in cache:
            folder = tmp_path_factory.mktemp(f'{scenario}_{controller}')
            cfg = EpisodeConfig(
                scenario=scenario,
                controller=controller,
                log_dir=str(folder / 'logs'),
                record=str(folder / 'bag') if record else '',
                kill=dict(kill or {}),
                wall_timeout=240.0,
            )
            cache[key] = run_episode(cfg)
        return cache[key]

    return get


def assert_within_steering_limits(result):
    s = result.steering
    assert s.commands > 0
    assert s.max_abs_steering_deg <= 30.0 + 1e-3
    assert s.max_abs_steering_rate_deg_s <= 70.0 * 1.001
    assert s.rate_limit_violations == 0


@pytest.mark.parametrize('scenario', ['empty', 'wall_gap', 'forest', 'paper_like'])
def test_vphmpc_reaches_the_goal_without_collision_within_the_steering_limits(episodes, scenario):
    result = episodes(scenario, record=scenario == 'paper_like')
    assert result.outcome == 'reached', result.error or result.sim.get('collision')
    assert result.dead_nodes == [] and result.missed_deadlines == 0
    assert result.min_clearance > 0.0
    assert_within_steering_limits(result)


def test_vphmpc_backs_out_of_a_dead_end_and_reaches_the_goal(episodes):
    """Issue 15: a 1.6 m wide corridor closed at its far end lies straight between the start and the goal. The
    manta cannot turn inside it (its turning circle is 2.08 m across), so the only way to the goal is out backwards
    and round: the retracing recovery must reverse (along the path it came), and no reverse may touch a wall."""
    result = episodes('dead_end')
    assert result.outcome == 'reached', result.error or result.sim.get('collision')
    assert result.steering.reversing_steps > 0
    assert result.min_clearance > 0.0 and result.missed_deadlines == 0
    assert_within_steering_limits(result)


def test_the_narrow_gap_is_half_again_the_body_width_straight_ahead():
    # the two wall boxes (walls lengthened by thickness/2 at each end): the gap between their facing ends is
    # 1.5 x 0.45 m = 0.675 m, centred on the line from the start to the goal, which it crosses at right angles
    scenario = load_scenario('narrow_gap')
    corners = boxes_corners(boxes_array(scenario.world.boxes))  # (2, 4, 2)
    lower, upper = sorted(corners, key=lambda c: c[:, 1].mean())
    gap = upper[:, 1].min() - lower[:, 1].max()
    assert gap == pytest.approx(1.5 * MANTA.body_width, abs=1e-9)
    assert 0.5 * (upper[:, 1].min() + lower[:, 1].max()) == pytest.approx(scenario.start.y) == scenario.goal.y
    assert lower[:, 0].min() > scenario.start.x + 1.0 and lower[:, 0].max() < scenario.goal.x - 1.0
    # round a wall end and back (2 x hypot(6, 25) = 51 m): farther than the UGV drives within the time limit at the
    # MPC's reference speed, 1 m/s (config/mpc.yaml)
    detour = 2.0 * np.hypot(0.5 * (scenario.goal.x - scenario.start.x), upper[:, 1].max())
    assert detour > scenario.time_limit * 1.0


def test_vphmpc_drives_through_a_gap_half_again_the_body_width(episodes):
    """Issue 15: the paper's strip, 2R = 1.01 m wide (R the circle round the body), closes a 0.675 m gap by
    construction; vphmpc's VPH+ uses the body's strip (0.275 m each side) through gaps, and the path check and the
    turning mask keep the body off the wall's ends. No contact, no recovery."""
    result = episodes('narrow_gap')
    assert result.outcome == 'reached', result.error or result.sim.get('collision')
    assert result.min_clearance > 0.0 and result.steering.reversing_steps == 0
    assert_within_steering_limits(result)


def test_vphmpc_drives_the_demo_without_reversing(episodes):
    """Issue 15: on paper_like (``make demo``) vphmpc reverses at no step, and reaches within 5 % of vph_only's
    time (the same VPH+ without the MPC)."""
    result = episodes('paper_like', record=True)
    baseline = episodes('paper_like', 'vph_only')
    assert result.outcome == baseline.outcome == 'reached'
    assert result.steering.reversing_steps == 0
    assert result.time <= 1.05 * baseline.time


def test_vph_only_jumps_where_vphmpc_is_smooth(episodes):
    """The paper's Fig. 9 claim. vph_only commands the heading error clipped to ±30° with no rate limit: wherever
    VPH+ switches direction by more than 3.5° (70°/s over one 0.05 s step) it jumps, so it must break the rate
    limit at least once and its RMS Δδ must exceed the MPC's, whose every step is bounded by 3.5°. A 20 % margin:
    both controllers steer most of the time through the same slow turns, so the RMS of the whole run dilutes the
    jumps (measured: 2.2° vs 1.3-1.7°, see the closing note of the stack issue)."""
    mpc = episodes('paper_like', record=True)
    baseline = episodes('paper_like', 'vph_only')
    assert baseline.steering.rate_limit_violations > 0
    assert mpc.steering.rate_limit_violations == 0
    assert baseline.steering.rms_delta_steering_deg > 1.2 * mpc.steering.rms_delta_steering_deg


def _bag(result, topic):
    return list(read_messages(result.bag, [topic]))


def test_the_bag_holds_every_topic_at_its_rate_and_agrees_with_the_result(episodes):
    result = episodes('paper_like', record=True)
    scans = len(_bag(result, '/scan'))
    expected_scans = result.time / SCAN_PERIOD  # one scan per period from t = 0 to the end (+-1 at each end)
    assert abs(scans - expected_scans) <= 2
    # lock-step: every scan answered by exactly one status and one command; odometry and tf with every scan
    for topic in ('/vph/status', '/drive', '/odom', '/tf', '/clock', '/vph/histogram', '/vph/markers'):
        assert abs(len(_bag(result, topic)) - scans) <= 2, topic
    headings = {stamp_to_sec(m.msg.header.stamp) for m in _bag(result, '/vph/desired_heading')}
    assert 0 < len(headings) <= scans
    # one predicted path per MPC solve: every heading's, except where the recovery reversed (speed < 0, no plan)
    reversing = {stamp_to_sec(m.msg.header.stamp) for m in _bag(result, '/drive') if m.msg.drive.speed < 0.0}
    paths = {stamp_to_sec(m.msg.header.stamp) for m in _bag(result, '/mpc/predicted_path')}
    assert paths == headings - reversing
    assert len(_bag(result, '/goal_pose')) >= 1 and len(_bag(result, '/diagnostics')) > 0
    episode = [m.msg.status[0] for m in _bag(result, '/sim/episode')]
    final = episode[-1]
    values = {kv.key: float(kv.value) for kv in final.values if kv.key in ('time', 'path_length')}
    assert final.message == result.outcome
    assert values['time'] == pytest.approx(result.time, abs=1e-6)
    assert values['path_length'] == pytest.approx(result.path_length, rel=1e-6)
    # the path length from the recorded odometry: chords between consecutive poses, as the simulator counts it
    xy = np.array([(m.msg.pose.pose.position.x, m.msg.pose.pose.position.y) for m in _bag(result, '/odom')])
    travelled = float(np.sum(np.hypot(*np.diff(xy, axis=0).T)))
    assert travelled == pytest.approx(result.path_length, rel=0.01)


def test_an_independent_mcap_reader_decodes_every_message_of_every_topic(episodes):
    """Foxglove's way of reading a bag (``mcap`` + ``mcap-ros2-support``, independent of rosbags): every message of
    every topic decodes from the schemas the bag carries, ackermann_msgs included, and agrees with rosbags.
    """
    result = episodes('paper_like', record=True)
    (path,) = Path(result.bag).glob('*.mcap')
    counts: Counter[str] = Counter()
    drives = []
    with path.open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for schema, channel, _, decoded in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            if channel.topic == '/drive':
                assert schema.name == 'ackermann_msgs/msg/AckermannDriveStamped'
                drives.append((decoded.header.stamp.sec, decoded.header.stamp.nanosec, decoded.drive.speed))
    with Reader(Path(result.bag)) as bag:
        topics = {connection.topic for connection in bag.connections}
    by_rosbags = Counter(m.topic for m in read_messages(result.bag, topics))
    assert set(counts) == topics and len(topics) >= 12
    assert counts == by_rosbags
    expected = [(m.msg.header.stamp.sec, m.msg.header.stamp.nanosec, m.msg.drive.speed) for m in _bag(result, '/drive')]
    assert drives == expected


def test_lock_step_runs_are_reproducible(episodes):
    recorded = episodes('paper_like', record=True)
    again = episodes('paper_like')
    # a missed lock-step deadline (a step over lockstep_timeout of wall time: a starved machine) changes the run
    assert (again.missed_deadlines, recorded.missed_deadlines) == (0, 0)
    assert (again.outcome, again.time, again.path_length) == (recorded.outcome, recorded.time, recorded.path_length)
    assert again.steering == recorded.steering


def test_killing_vph_node_brakes_the_vehicle_and_the_runner_names_the_dead_node(episodes):
    result = episodes('empty', record=True, kill={'vph_node': 5.0})
    assert [d['node'] for d in result.dead_nodes] == ['vph_node']
    assert result.dead_nodes[0]['exit_code'] == -9
    assert result.outcome == 'error' and 'vph_node' in result.error
    (kill,) = result.kills  # the runner reports the kill it did
    assert kill['node'] == 'vph_node' and kill['killed'] and kill['at'] == 5.0 and kill['sim_time'] >= 5.0
    death = result.dead_nodes[0]['sim_time']
    odom = [(stamp_to_sec(m.msg.header.stamp), m.msg.twist.twist.linear.x) for m in _bag(result, '/odom')]
    speed_at_death = max(v for t, v in odom if t <= death)
    assert speed_at_death > 0.5, 'the vehicle was driving when vph_node died'
    brakes = [
        stamp_to_sec(m.msg.header.stamp)
        for m in _bag(result, '/drive')
        if stamp_to_sec(m.msg.header.stamp) > death and m.msg.drive.speed == 0.0
    ]
    assert brakes and brakes[0] - death <= 0.5, 'the watchdog commands a stop within 0.5 s of sim time'
    # then the vehicle stops at its deceleration limit: v / a_max later, plus a scan period of slack
    stop_by = brakes[0] + speed_at_death / MANTA.max_deceleration + SCAN_PERIOD
    after = [v for t, v in odom if t >= stop_by]
    assert after and max(abs(v) for v in after) < 0.05
