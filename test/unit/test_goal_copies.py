"""Which goals vph_node and mpc_node handle (:class:`vphmpc_ros.ros.goals.GoalCopies`): each sample of a latched
publisher once, although it arrives on both goal subscriptions (0: transient local, 1: volatile)."""

from geometry_msgs.msg import PoseStamped

from vphmpc_ros.ros.goals import GoalCopies, goal_key

LATCHED, VOLATILE = 0, 1


def test_the_copy_on_the_other_subscription_is_dropped_in_either_order():
    copies = GoalCopies()
    assert copies.take('A', LATCHED)
    assert not copies.take('A', VOLATILE)
    assert copies.take('B', VOLATILE)  # the volatile copy first this time
    assert not copies.take('B', LATCHED)
    assert copies.duplicates == 2


def test_two_latched_goals_in_flight_are_each_taken_once():
    # A and B published back to back: both reach the transient-local subscription before their volatile copies
    copies = GoalCopies()
    assert [copies.take(k, LATCHED) for k in 'AB'] == [True, True]
    assert [copies.take(k, VOLATILE) for k in 'AB'] == [False, False]
    assert copies.duplicates == 2


def test_the_same_goal_sent_again_by_a_volatile_publisher_is_taken_each_time():
    # `ros2 topic pub --once` A, B, A (no stamp): only the volatile subscription gets them, none is a copy
    copies = GoalCopies()
    assert [copies.take(k, VOLATILE) for k in 'ABA'] == [True, True, True]
    assert copies.duplicates == 0


def test_each_goal_is_paired_once():
    # a latched publisher sends A twice (two samples, four arrivals): each sample is taken once
    copies = GoalCopies()
    assert [copies.take('A', s) for s in (LATCHED, VOLATILE, LATCHED, VOLATILE)] == [True, False, True, False]
    assert copies.duplicates == 2


def test_the_key_tells_goals_by_frame_stamp_position_and_orientation():
    def goal(**change):
        msg = PoseStamped()
        msg.header.frame_id = change.get('frame', 'odom')
        msg.header.stamp.sec = change.get('sec', 3)
        msg.pose.position.x = change.get('x', 1.0)
        msg.pose.orientation.w = change.get('w', 1.0)
        return msg

    assert goal_key(goal()) == goal_key(goal())
    for change in ({'frame': 'map'}, {'sec': 4}, {'x': 1.5}, {'w': 0.0}):
        assert goal_key(goal(**change)) != goal_key(goal())
