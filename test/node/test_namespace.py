"""vph_node and mpc_node started under ``__ns:=/r1`` (one robot of several): every topic of theirs is under /r1, but
/diagnostics and /clock stay absolute. A scan goes through both nodes to a /r1/drive answer."""

import math

import rclpy
from ackermann_msgs.msg import AckermannDriveStamped
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan

from vphmpc_ros.nodes.mpc_node import MpcNode
from vphmpc_ros.nodes.vph_node import VphNode
from vphmpc_ros.ros.conversions import sec_to_stamp, stamp_key, yaw_to_quaternion
from vphmpc_ros.ros.processes import spin_until

T0 = 100.0  # [s] sim time
NAMESPACE = ['--ros-args', '-r', '__ns:=/r1']
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
ABSOLUTE = {
    '/diagnostics',
    '/clock',
    '/tf_static',
    '/parameter_events',
    '/rosout',
}  # the last two: every rclpy node's own


def topics_of(names_and_types):
    return {name for name, _ in names_and_types}


def test_both_nodes_talk_under_their_namespace_and_diagnostics_stay_absolute(ros_context, executor):
    sim_time = [Parameter('use_sim_time', value=True)]
    vph = VphNode(context=ros_context, cli_args=NAMESPACE, parameter_overrides=sim_time)
    mpc = MpcNode(context=ros_context, cli_args=NAMESPACE, parameter_overrides=sim_time)
    sim = rclpy.create_node('fake_sim', context=ros_context)  # in the root namespace
    for node in (vph, mpc, sim):
        executor.add_node(node)
    clock_pub = sim.create_publisher(Clock, '/clock', 10)
    scan_pub = sim.create_publisher(LaserScan, '/r1/scan', qos_profile_sensor_data)
    odom_pub = sim.create_publisher(Odometry, '/r1/odom', 10)
    goal_pub = sim.create_publisher(PoseStamped, '/r1/goal_pose', LATCHED)
    drives, unprefixed, diagnostics = [], [], set()
    sim.create_subscription(AckermannDriveStamped, '/r1/drive', drives.append, 10)
    sim.create_subscription(AckermannDriveStamped, '/drive', unprefixed.append, 10)
    sim.create_subscription(
        DiagnosticArray, '/diagnostics', lambda msg: diagnostics.update(s.name for s in msg.status), 10
    )

    def clock_at_t0():
        clock_pub.publish(Clock(clock=sec_to_stamp(T0)))
        return all(n.get_clock().now().nanoseconds == int(T0 * 1e9) for n in (vph, mpc))

    spin_until(executor, clock_at_t0, 5.0, 'both nodes on the /clock of the root namespace')
    spin_until(
        executor,
        lambda: scan_pub.get_subscription_count() == 2 and odom_pub.get_subscription_count() == 2,
        5.0,
        'discovery of /r1/scan and /r1/odom',
    )
    odom = Odometry()
    odom.header.stamp, odom.header.frame_id, odom.child_frame_id = sec_to_stamp(T0), 'odom', 'base_link'
    odom.pose.pose.orientation = yaw_to_quaternion(0.0)
    odom_pub.publish(odom)
    goal = PoseStamped()
    goal.header.frame_id = 'odom'
    goal.pose.position.x = 20.0
    goal_pub.publish(goal)
    spin_until(executor, lambda: vph._goal is not None, 5.0, 'the goal on /r1/goal_pose')
    scan = LaserScan(angle_min=-math.pi / 2, angle_max=math.pi / 2, angle_increment=math.radians(1.0))
    scan.range_max, scan.ranges = 30.0, [math.inf] * 181
    scan.header.stamp, scan.header.frame_id = sec_to_stamp(T0), 'laser'
    scan_pub.publish(scan)
    spin_until(executor, lambda: drives, 5.0, 'the /r1/drive answering the scan, through /r1/vph/*')
    assert stamp_key(drives[0].header.stamp) == stamp_key(sec_to_stamp(T0)) and drives[0].drive.speed > 0.0
    spin_until(executor, lambda: {'vph_node: VPH+', 'mpc_node: MPC'} <= diagnostics, 5.0, '/diagnostics of both')
    assert unprefixed == []

    vph_out = topics_of(sim.get_publisher_names_and_types_by_node('vph_node', '/r1'))
    vph_in = topics_of(sim.get_subscriber_names_and_types_by_node('vph_node', '/r1'))
    mpc_out = topics_of(sim.get_publisher_names_and_types_by_node('mpc_node', '/r1'))
    mpc_in = topics_of(sim.get_subscriber_names_and_types_by_node('mpc_node', '/r1'))
    assert {'/r1/vph/status', '/r1/vph/desired_heading', '/r1/vph/histogram', '/r1/vph/markers'} <= vph_out
    assert {'/r1/scan', '/r1/odom', '/r1/goal_pose', '/clock'} <= vph_in
    assert {'/r1/drive', '/r1/mpc/predicted_path', '/diagnostics'} <= mpc_out
    assert {'/r1/vph/status', '/r1/vph/desired_heading', '/r1/scan', '/r1/odom', '/clock'} <= mpc_in
    for topic in vph_out | vph_in | mpc_out | mpc_in:
        assert topic.startswith('/r1/') or topic in ABSOLUTE, topic
