"""The QoS event handlers of the project's publishers and subscriptions: only those that can tell something.

rclpy gives every publisher and subscription two default event handlers (incompatible QoS, incompatible type),
each a waitable that the executor adds to its wait set and checks at every wake-up. With about ten topics a node
they were close to half of the cost of each wake-up, and a lock-step cycle wakes the nodes about ten times (the
A/B over the whole stack, with its command ``tools/bench_stack.py``: README, "Speed of the whole stack").

What is kept: on a subscription that can meet an incompatible publisher (one asking for reliable delivery or for
transient-local durability), the warning rclpy's default gives, since such a publisher is the classic reason a
node sees no data (a best-effort odometry driver; a volatile goal from RViz for a latched goal subscription). A
best-effort volatile subscription (the scans) matches every publisher and gets none. Publishers get none: the
subscribing side warns (RViz and ``ros2 topic echo`` do so too).
"""

from __future__ import annotations

from rclpy.event_handler import PublisherEventCallbacks, QoSRequestedIncompatibleQoSInfo, SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_policy_name_from_kind


def can_meet_incompatible_publisher(qos: QoSProfile | int) -> bool:
    """Whether a subscription with ``qos`` (a profile, or a depth: reliable and volatile) can be incompatible with
    some publisher's QoS: when it asks for reliable delivery or transient-local durability.
    """
    if isinstance(qos, int):
        return True
    return qos.reliability != ReliabilityPolicy.BEST_EFFORT or qos.durability == DurabilityPolicy.TRANSIENT_LOCAL


def subscription_events(node, topic: str, qos: QoSProfile | int) -> SubscriptionEventCallbacks:
    """The event callbacks for ``node``'s subscription to ``topic`` with ``qos``: the incompatible-QoS warning
    where one can occur (see the module docstring), nothing else.
    """
    if not can_meet_incompatible_publisher(qos):
        return SubscriptionEventCallbacks(use_default_callbacks=False)
    logger = node.get_logger()

    def warn(event: QoSRequestedIncompatibleQoSInfo) -> None:
        logger.warning(
            f"a publisher on '{topic}' offers incompatible QoS: no messages will be received from it "
            f'(last incompatible policy: {qos_policy_name_from_kind(event.last_policy_kind)})'
        )

    return SubscriptionEventCallbacks(incompatible_qos=warn, use_default_callbacks=False)


def publisher_events() -> PublisherEventCallbacks:
    """The event callbacks of the project's publishers: none (see the module docstring)."""
    return PublisherEventCallbacks(use_default_callbacks=False)


def subscribe(node, msg_type, topic: str, callback, qos: QoSProfile | int, **kwargs):
    """``node.create_subscription`` with the event callbacks of :func:`subscription_events`; ``kwargs`` go through."""
    return node.create_subscription(
        msg_type, topic, callback, qos, event_callbacks=subscription_events(node, topic, qos), **kwargs
    )


def advertise(node, msg_type, topic: str, qos: QoSProfile | int):
    """``node.create_publisher`` with the event callbacks of :func:`publisher_events` (none)."""
    return node.create_publisher(msg_type, topic, qos, event_callbacks=publisher_events())
