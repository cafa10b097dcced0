"""The ``goal_pose`` subscription of vph_node and mpc_node: goals from every ordinary publisher, each taken once.

RViz's "2D Goal Pose" and ``ros2 topic pub --once`` publish reliable and volatile; the simulator latches its goal
(reliable, transient local, depth 1) so that a node that starts later still gets it. No single subscription takes
both: a transient-local one is incompatible with a volatile publisher (DDS delivers nothing), a volatile one misses
a latched goal published before it matched. So :func:`subscribe_goal` makes two, transient local first (the
executor takes ready messages in the order of creation, so a latched goal is handled as before), then volatile.

A sample of a latched publisher reaches both. :class:`GoalSamples` keeps the second copy out by the sample's
identity, (source timestamp, publication sequence number) of its ``MessageInfo``, the same for the copies of one
sample; so every goal is handled once, in the order it arrives, and a lock-step run gives the same goals in the
same order as with one subscription. It also drops a late copy of an older sample (both its source timestamp and
its sequence number below those of the goal in use): a latched sample resent at a match after a newer goal came
in on the other subscription.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any

from geometry_msgs.msg import PoseStamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from vphmpc_ros.ros.events import subscribe

GOAL_TOPIC = 'goal_pose'
#: the simulator's latched goal (and a latched RViz display); matches transient-local publishers only
LATCHED_GOAL_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
#: RViz's "2D Goal Pose", ``ros2 topic pub``: matches every reliable publisher, volatile or latched
VOLATILE_GOAL_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
#: how many goal subscriptions :func:`subscribe_goal` makes (the simulator's lock-step start waits for all)
GOAL_SUBSCRIPTIONS = 2
_REMEMBERED = 16  # sample identities kept: far more than the copies that can be in flight at once
_UNSUPPORTED = (0, 2**64 - 1)  # sequence numbers of an rmw that gives none (RMW_MESSAGE_INFO_SEQUENCE_NUMBER_...)


class GoalSamples:
    """Which goal samples to handle: each sample once, never a late copy of an older one (module docstring).

    Pure (no ROS): :meth:`take` gets the ``MessageInfo`` fields of each sample as they arrive.
    """

    def __init__(self) -> None:
        self._seen: deque[tuple[int, int]] = deque(maxlen=_REMEMBERED)
        self._current: tuple[int, int] | None = None  # (source timestamp [ns], sequence number) of the goal in use
        self.duplicates = 0  # copies dropped (a latched publisher reaches both subscriptions)
        self.stale = 0  # late copies of an older sample dropped

    def take(self, source_timestamp: int, sequence_number: int) -> bool:
        """Whether to handle the sample published at ``source_timestamp`` [ns] with ``sequence_number``."""
        if sequence_number in _UNSUPPORTED:  # no identity to tell copies apart: handle every one
            return True
        key = (source_timestamp, sequence_number)
        if key in self._seen:
            self.duplicates += 1
            return False
        self._seen.append(key)
        if self._current is not None and key[0] < self._current[0] and key[1] < self._current[1]:
            self.stale += 1
            return False
        self._current = key
        return True


def subscribe_goal(node, callback: Callable[[Any], None]) -> GoalSamples:
    """Subscribe ``node`` to ``goal_pose`` (``geometry_msgs/PoseStamped``) twice, transient local then volatile;
    ``callback(msg)`` gets every goal once. Returns the filter (its counters tell the copies it dropped).
    """
    samples = GoalSamples()

    def on_goal(msg, info) -> None:
        if samples.take(int(info['source_timestamp']), int(info['publication_sequence_number'])):
            callback(msg)

    for qos in (LATCHED_GOAL_QOS, VOLATILE_GOAL_QOS):
        subscribe(node, PoseStamped, GOAL_TOPIC, on_goal, qos)
    return samples
