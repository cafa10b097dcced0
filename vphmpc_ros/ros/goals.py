"""The ``goal_pose`` subscription of vph_node and mpc_node: goals from every ordinary publisher, each taken once.

RViz's "2D Goal Pose" and ``ros2 topic pub --once`` publish reliable and volatile; the simulator latches its goal
(reliable, transient local, depth 1) so that a node that starts later still gets it. No single subscription takes
both: a transient-local one is incompatible with a volatile publisher (DDS delivers nothing), a volatile one misses
a latched goal published before it matched. So :func:`subscribe_goal` makes two, transient local and volatile.

A sample of a latched publisher reaches both, once each. :class:`GoalCopies` keeps the second copy out: a goal that
arrives on one subscription equal, field for field, to a goal taken from the other one and not yet paired is that
goal's copy (each of the latched publisher's samples has one copy per subscription, so each is paired once). A
volatile publisher's goal reaches the volatile subscription alone and a latched goal resent at a match the
transient-local one alone, so neither is mistaken for a copy of a goal of the same subscription: the same goal sent
twice by ``ros2 topic pub --once`` is taken twice. So every goal is handled once, in the order it arrives, and a
lock-step run gives the same goals in the same order as with one subscription.

The copies are told apart by their content, not by the samples' ``MessageInfo`` (source timestamp, sequence
number), because the stack's executor, rclpy's ``EventsExecutor`` (:mod:`vphmpc_ros.ros.executor`), cannot deliver
a ``MessageInfo`` (rclpy 7.1.5: ``SystemError`` on the first message). What that costs: a goal resent by a latched
publisher at a late match (after a newer goal came from elsewhere) is taken, as any goal that arrives later.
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
_REMEMBERED = 16  # unpaired goals kept per subscription: far more than the copies that can be in flight at once


def goal_key(msg) -> tuple:
    """What tells two goal messages apart: frame, stamp, position and orientation (equal for the copies of a sample)."""
    p, q, stamp = msg.pose.position, msg.pose.orientation, msg.header.stamp
    return (msg.header.frame_id, stamp.sec, stamp.nanosec, p.x, p.y, p.z, q.x, q.y, q.z, q.w)


class GoalCopies:
    """Which goals to handle: each of a latched publisher's samples once (module docstring).

    Pure (no ROS): :meth:`take` gets each goal's :func:`goal_key` and the subscription (0 or 1) it arrived on.
    """

    def __init__(self) -> None:
        self._unpaired: tuple[deque[tuple], deque[tuple]] = (deque(maxlen=_REMEMBERED), deque(maxlen=_REMEMBERED))
        self.duplicates = 0  # copies dropped (a latched publisher reaches both subscriptions)

    def take(self, key: tuple, subscription: int) -> bool:
        """Whether to handle the goal ``key`` that arrived on ``subscription``: not when it is the copy of an unpaired
        goal taken from the other subscription (which is then paired).
        """
        other = self._unpaired[1 - subscription]
        if key in other:
            other.remove(key)
            self.duplicates += 1
            return False
        self._unpaired[subscription].append(key)
        return True


def subscribe_goal(node, callback: Callable[[Any], None]) -> GoalCopies:
    """Subscribe ``node`` to ``goal_pose`` (``geometry_msgs/PoseStamped``) twice, transient local then volatile;
    ``callback(msg)`` gets every goal once. Returns the filter (its counter tells the copies it dropped).
    """
    copies = GoalCopies()

    def on_goal_of(subscription: int) -> Callable[[Any], None]:
        def on_goal(msg) -> None:
            if copies.take(goal_key(msg), subscription):
                callback(msg)

        return on_goal

    for index, qos in enumerate((LATCHED_GOAL_QOS, VOLATILE_GOAL_QOS)):
        subscribe(node, PoseStamped, GOAL_TOPIC, on_goal_of(index), qos)
    return copies
