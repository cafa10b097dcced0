"""The nodes' rclpy plumbing: the executor without a wasted wake-up per callback (vphmpc_ros/ros/executor.py) and the
QoS event handlers kept only where they can tell something (vphmpc_ros/ros/events.py)."""

import rclpy
import rclpy.executors
from rcl_interfaces.srv import GetParameters
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from std_msgs.msg import Header

from vphmpc_ros.ros.events import can_meet_incompatible_publisher, publisher_events, subscription_events
from vphmpc_ros.ros.processes import spin_until

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def counting_wait_sets(monkeypatch):
    """Patch rclpy's WaitSet so that every wait is recorded as (subscriptions, guard conditions, timers) ready."""
    waits = []
    base = rclpy.executors._rclpy.WaitSet

    class CountingWaitSet(base):
        def wait(self, timeout):
            result = super().wait(timeout)
            waits.append(
                tuple(len(self.get_ready_entities(kind)) for kind in ('subscription', 'guard_condition', 'timer'))
            )
            return result

    monkeypatch.setattr(rclpy.executors._rclpy, 'WaitSet', CountingWaitSet)
    return waits


def test_a_message_wakes_the_executor_once_and_timers_and_services_still_run(ros_context, executor, monkeypatch):
    waits = counting_wait_sets(monkeypatch)
    node = rclpy.create_node('plumbing', context=ros_context)
    peer = rclpy.create_node('plumbing_peer', context=ros_context)
    executor.add_node(node)
    executor.add_node(peer)
    received, ticks = [], []
    node.create_subscription(Header, '/plumbing', received.append, RELIABLE)
    publisher = peer.create_publisher(Header, '/plumbing', RELIABLE)
    spin_until(executor, lambda: publisher.get_subscription_count() == 1, 5.0, 'the subscription to match')
    waits.clear()
    for k in range(30):
        publisher.publish(Header(frame_id=str(k)))
        spin_until(executor, lambda k=k: len(received) == k + 1, 5.0, f'message {k}')
        executor.spin_once(timeout_sec=0.01)  # nothing is due: this wait should end by its timeout
    assert [m.frame_id for m in received] == [str(k) for k in range(30)]
    # rclpy's own single-threaded executor wakes once more after each callback, for its guard condition alone
    # (30 such waits here); this one does not
    guard_only = [w for w in waits if w[1] > 0 and w[0] == 0 and w[2] == 0]
    assert len(guard_only) <= 2, waits

    node.create_timer(0.01, lambda: ticks.append(1))
    spin_until(executor, lambda: len(ticks) >= 5, 5.0, 'five timer ticks')
    node.declare_parameter('answer', 42)
    client = peer.create_client(GetParameters, '/plumbing/get_parameters')
    spin_until(executor, client.service_is_ready, 5.0, 'the parameter service')
    future = client.call_async(GetParameters.Request(names=['answer']))
    spin_until(executor, future.done, 5.0, 'the parameter service to answer')
    assert future.result().values[0].integer_value == 42


def test_only_subscriptions_that_can_meet_an_incompatible_publisher_get_an_event_handler(ros_context):
    assert can_meet_incompatible_publisher(10)  # a depth: reliable, volatile
    assert can_meet_incompatible_publisher(RELIABLE) and can_meet_incompatible_publisher(LATCHED)
    assert can_meet_incompatible_publisher(
        QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    )
    assert not can_meet_incompatible_publisher(qos_profile_sensor_data)
    node = rclpy.create_node('plumbing_handlers', context=ros_context)
    try:
        before = len(list(node.waitables))  # rclpy's own (the parameter-events publisher's)
        for topic, qos in (('/a', RELIABLE), ('/b', qos_profile_sensor_data), ('/c', LATCHED)):
            node.create_subscription(
                Header, topic, lambda msg: None, qos, event_callbacks=subscription_events(node, topic, qos)
            )
        node.create_publisher(Header, '/d', RELIABLE, event_callbacks=publisher_events())
        assert len(list(node.waitables)) - before == 2  # /a and /c; none for the best-effort /b and the publisher
    finally:
        node.destroy_node()


class _RecordingLogger:
    def __init__(self):
        self.warnings = []

    def warning(self, text):
        self.warnings.append(text)


class _NodeWithRecordingLogger:
    def __init__(self):
        self.logger = _RecordingLogger()

    def get_logger(self):
        return self.logger


def test_an_incompatible_publisher_is_warned_about(ros_context, executor):
    node = rclpy.create_node('plumbing_listener', context=ros_context)
    talker = rclpy.create_node('plumbing_talker', context=ros_context)
    executor.add_node(node)
    executor.add_node(talker)
    reporter = _NodeWithRecordingLogger()
    node.create_subscription(
        Header,
        '/qos_probe',
        lambda msg: None,
        RELIABLE,
        event_callbacks=subscription_events(reporter, '/qos_probe', RELIABLE),
    )
    talker.create_publisher(Header, '/qos_probe', BEST_EFFORT)  # a reliable reader cannot match it
    spin_until(executor, lambda: reporter.logger.warnings, 5.0, 'the incompatible-QoS warning')
    assert "'/qos_probe'" in reporter.logger.warnings[0] and 'RELIABILITY' in reporter.logger.warnings[0]
