"""The nodes' rclpy plumbing: the executor (vphmpc_ros/ros/executor.py: rclpy's EventsExecutor, polled) and the
QoS event handlers kept only where they can tell something (vphmpc_ros/ros/events.py)."""

import threading
import time

import rclpy
import rclpy.executors
from rcl_interfaces.srv import GetParameters
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from std_msgs.msg import Header

from vphmpc_ros.ros.events import can_meet_incompatible_publisher, publisher_events, subscription_events
from vphmpc_ros.ros.executor import spin_until_shutdown
from vphmpc_ros.ros.processes import spin_until

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def counting_wait_sets(monkeypatch):
    """Patch rclpy's WaitSet so that every wait set built is recorded."""
    built = []
    base = rclpy.executors._rclpy.WaitSet

    class CountingWaitSet(base):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            built.append(self)

    monkeypatch.setattr(rclpy.executors._rclpy, 'WaitSet', CountingWaitSet)
    return built


def test_messages_timers_and_services_run_without_a_wait_set(ros_context, executor, monkeypatch):
    built = counting_wait_sets(monkeypatch)
    node = rclpy.create_node('plumbing', context=ros_context)
    peer = rclpy.create_node('plumbing_peer', context=ros_context)
    executor.add_node(node)
    executor.add_node(peer)
    received, ticks = [], []
    node.create_subscription(Header, '/plumbing', received.append, RELIABLE)
    publisher = peer.create_publisher(Header, '/plumbing', RELIABLE)
    spin_until(executor, lambda: publisher.get_subscription_count() == 1, 5.0, 'the subscription to match')
    for k in range(30):
        publisher.publish(Header(frame_id=str(k)))
        spin_until(executor, lambda k=k: len(received) == k + 1, 5.0, f'message {k}')
    assert [m.frame_id for m in received] == [str(k) for k in range(30)]

    node.create_timer(0.01, lambda: ticks.append(1))
    spin_until(executor, lambda: len(ticks) >= 5, 5.0, 'five timer ticks')
    node.declare_parameter('answer', 42)
    client = peer.create_client(GetParameters, '/plumbing/get_parameters')
    spin_until(executor, client.service_is_ready, 5.0, 'the parameter service')
    future = client.call_async(GetParameters.Request(names=['answer']))
    spin_until(executor, future.done, 5.0, 'the parameter service to answer')
    assert future.result().values[0].integer_value == 42
    # rclpy's wait-set executors build a wait set per message taken (about ten per lock-step cycle); this one none
    assert built == []


def test_spinning_until_shutdown_sleeps_while_nothing_happens(ros_context, executor):
    # the EventsExecutor's own spin() keeps a core busy while idle (a second of CPU per second); the nodes' loop
    # waits for events instead: over 1 s of an idle node it uses a small fraction of that
    node = rclpy.create_node('plumbing_idle', context=ros_context)
    node.create_subscription(Header, '/plumbing_idle', lambda msg: None, RELIABLE)
    executor.add_node(node)
    stop = threading.Timer(1.0, lambda: rclpy.try_shutdown(context=ros_context))
    cpu = time.thread_time()
    stop.start()
    spin_until_shutdown(executor)
    used = time.thread_time() - cpu
    assert not ros_context.ok()
    assert used < 0.3, f'{used:.2f} s of CPU in 1 s of an idle spin'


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
