"""The Foxglove live view over DDS: a WebSocket client subscribes the scan channel of a bridge fed by a small
publisher and decodes the CDR it receives into a LaserScan; /scan is read from the start (the simulator counts the
bridge among its readers), other topics only while watched; messages and
the server's clock carry the sim time; ``vphmpc-run`` refuses a port in use before a node starts.
"""

from __future__ import annotations

import math
import os
import socket
import time

import numpy as np
import pytest
import rclpy
from nav_msgs.msg import Odometry
from rclpy.qos import qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan

from vphmpc_ros.apps import runner
from vphmpc_ros.apps.foxglove_bridge import FoxgloveBridge, ros2msg_schema
from vphmpc_ros.apps.foxglove_viewer import FoxgloveViewer
from vphmpc_ros.recording.bag_io import CONTRACT_BY_NAME
from vphmpc_ros.ros.events import advertise
from vphmpc_ros.ros.processes import spin_until

BEAMS = 181
SIM_TIME = (12, 500_000_000)  # [s, ns] of the /clock the source publishes: 12.5 s


def scan(k: int) -> LaserScan:
    """Scan ``k``: 181 beams over -90..+90 deg, every range k + 0.5 m but beam 7, a miss (+inf, REP 117)."""
    msg = LaserScan()
    msg.header.stamp.sec, msg.header.frame_id = SIM_TIME[0], 'laser'
    msg.angle_min, msg.angle_max, msg.angle_increment = -math.pi / 2, math.pi / 2, math.pi / 180
    msg.range_max = 80.0
    ranges = np.full(BEAMS, k + 0.5, dtype=np.float32)
    ranges[7] = np.inf
    msg.ranges = ranges.tolist()
    return msg


@pytest.fixture
def bridge():
    """A live view of /scan and /odom on a free port, on the test session's domain."""
    live = FoxgloveBridge(
        int(os.environ['ROS_DOMAIN_ID']), port=0, topics=(CONTRACT_BY_NAME['/scan'], CONTRACT_BY_NAME['/odom'])
    ).start()
    try:
        yield live
    finally:
        live.close()


@pytest.fixture
def source(executor):
    """A node publishing /scan (sensor-data QoS, as sim_node), /odom and /clock; returns (node, publishers)."""
    node = rclpy.create_node('scan_source', context=executor.context)
    executor.add_node(node)
    pubs = {
        '/scan': advertise(node, LaserScan, '/scan', qos_profile_sensor_data),
        '/odom': advertise(node, Odometry, '/odom', 10),
        '/clock': advertise(node, Clock, '/clock', 10),
    }
    return node, pubs


def publish_until(executor, pubs, predicate, timeout: float, what: str) -> None:
    """Publish the clock and scan k = 0, 1, ... every 20 ms until ``predicate()``."""
    deadline = time.monotonic() + timeout
    k = 0
    while not predicate():
        assert time.monotonic() < deadline, f'timed out after {timeout:.0f} s waiting for {what}'
        publish_clock(pubs)
        pubs['/scan'].publish(scan(k))
        k += 1
        executor.spin_once(timeout_sec=0.02)


def test_a_watched_scan_reaches_a_websocket_client_as_cdr_that_decodes_into_the_laser_scan(executor, source, bridge):
    _, pubs = source
    viewer = FoxgloveViewer(bridge.url, ['/scan']).start()
    try:
        publish_until(executor, pubs, lambda: '/scan' in viewer.first, 20.0, 'a scan at the client')
        received = viewer.first['/scan']
        channel = viewer.channels['/scan']
        got = deserialize_message(received.data, LaserScan)
        # wait for a time frame sent after the clock (the first polls may precede it)
        publish_until(executor, pubs, lambda: viewer.server_time == 12_500_000_000, 10.0, 'the server time')
    finally:
        viewer.close()
    assert (channel['encoding'], channel['schemaEncoding']) == ('cdr', 'ros2msg')
    assert channel['schemaName'] == 'sensor_msgs/msg/LaserScan'
    assert channel['schema'] == ros2msg_schema('sensor_msgs/msg/LaserScan')
    assert len(got.ranges) == BEAMS and got.header.frame_id == 'laser'
    k = got.ranges[0] - 0.5  # whichever scan came first: all its ranges but beam 7 are k + 0.5
    assert k == int(k) and math.isinf(got.ranges[7])
    assert np.array_equal(np.delete(np.array(got.ranges), 7), np.full(BEAMS - 1, k + 0.5, dtype=np.float32))
    assert (got.angle_min, got.angle_max) == pytest.approx((-math.pi / 2, math.pi / 2))
    assert received.log_time in (0, 12_500_000_000)  # the sim time, or 0 before the bridge has seen a clock


def publish_clock(pubs) -> None:
    clock = Clock()
    clock.clock.sec, clock.clock.nanosec = SIM_TIME
    pubs['/clock'].publish(clock)


def test_the_scan_is_read_from_the_start_and_other_topics_only_while_a_client_watches_them(executor, source, bridge):
    _, pubs = source
    # the simulator counts the live view among the scan's readers (runner.scan_subscribers): read unwatched too
    spin_until(executor, lambda: pubs['/scan'].get_subscription_count() == 1, 20.0, 'the bridge to read /scan')
    time.sleep(3 * bridge.poll_period)
    executor.spin_once(timeout_sec=0.1)
    assert bridge.subscribed_topics() == ['/scan']
    assert pubs['/odom'].get_subscription_count() == 0  # served, nobody watching: no subscription
    viewer = FoxgloveViewer(bridge.url, ['/odom']).start()
    try:
        # no clock is published: a watched topic is subscribed whether or not the simulator has started
        spin_until(executor, lambda: pubs['/odom'].get_subscription_count() == 1, 20.0, 'the bridge to subscribe')
        assert bridge.subscribed_topics() == ['/scan', '/odom']
    finally:
        viewer.close()
    spin_until(executor, lambda: pubs['/odom'].get_subscription_count() == 0, 20.0, 'the bridge to unsubscribe')
    assert bridge.subscribed_topics() == ['/scan']
    assert pubs['/scan'].get_subscription_count() == 1


def test_vphmpc_run_refuses_a_port_in_use_before_any_node_starts(tmp_path, capsys):
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        code = runner.main(['--scenario', 'empty', '--foxglove', str(port), '--log-dir', str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2
    assert f'--foxglove {port}: cannot serve the live view on 127.0.0.1:{port}' in err and 'in use' in err
    assert list(tmp_path.glob('*.log')) == []  # no node was started


def listening_addresses(port: int) -> set[str]:
    """The local addresses of the TCP sockets listening on ``port`` (Linux /proc/net/tcp and tcp6, state 0A)."""
    found = set()
    for table in ('/proc/net/tcp', '/proc/net/tcp6'):
        with open(table) as rows:
            for row in list(rows)[1:]:
                local, state = row.split()[1], row.split()[3]
                address, port_hex = local.split(':')
                if state == '0A' and int(port_hex, 16) == port:
                    found.add(address)
    return found


@pytest.mark.skipif(not os.path.exists('/proc/net/tcp'), reason='reads the Linux socket table')
def test_the_live_view_listens_on_the_loopback_address_only(bridge):
    assert listening_addresses(bridge.port) == {'0100007F'}  # 127.0.0.1, little-endian hex
