"""Odometry by stamp (vphmpc_ros/core/stamp_sync.py): the buffer's lookups and the one item waiting for its odometry.
Stamps are plain integers here (the nodes use nanoseconds); times are given, never read."""

from vphmpc_ros.core.stamp_sync import OdometryBuffer, OdometryWait


def test_buffer_answers_the_newest_sample_not_after_a_stamp():
    buffer = OdometryBuffer()
    assert buffer.at(5) is None and not buffer.covers(5) and buffer.newest is None
    for stamp in (10, 30, 20):  # out of order: placed by stamp
        buffer.add(stamp, f'odom{stamp}')
    assert [buffer.at(t) for t in (5, 10, 25, 30, 99)] == ['odom10', 'odom10', 'odom20', 'odom30', 'odom30']
    assert buffer.newest == 'odom30' and len(buffer) == 3
    assert buffer.covers(30) and not buffer.covers(31)
    buffer.add(20, 'again')  # an equal stamp replaces
    assert buffer.at(20) == 'again' and len(buffer) == 3


def test_buffer_keeps_only_its_capacity_dropping_the_oldest():
    buffer = OdometryBuffer(capacity=2)
    for stamp in (1, 2, 3):
        buffer.add(stamp, stamp)
    assert len(buffer) == 2 and buffer.at(1) == 2  # 1 is gone: the oldest left answers


def test_an_item_goes_at_once_without_any_odometry_or_when_its_odometry_is_here():
    wait = OdometryWait(0.05)
    assert wait.offer(10, 'scan10', wall=0.0) == ['scan10']  # no odometry at all: waiting would not help
    wait.add_odometry(10, 'odom10')
    assert wait.offer(10, 'again10', wall=0.0) == ['again10']  # covered by a sample of the same stamp
    assert wait.offer(5, 'scan5', wall=0.0) == ['scan5']  # covered by a newer one
    assert wait.deadline is None


def test_an_item_that_overtakes_its_odometry_waits_for_it():
    # DDS may deliver scan(t) before odom(t); the scan must go with odom(t), not the older odom(t - 1)
    wait = OdometryWait(0.05)
    wait.add_odometry(10, 'odom10')
    assert wait.offer(11, 'scan11', wall=100.0) == []
    assert wait.deadline == 100.05  # wall time of the offer + wait
    assert wait.add_odometry(9, 'odom9') == []  # an older sample does not cover it
    assert wait.add_odometry(11, 'odom11') == ['scan11']
    assert wait.odometry.at(11) == 'odom11' and wait.deadline is None


def test_without_its_odometry_an_item_goes_with_the_newest_older_one_at_the_deadline():
    wait = OdometryWait(0.1)
    wait.add_odometry(10, 'odom10')
    wait.offer(11, 'scan11', wall=0.0)
    assert wait.expire() == ['scan11'] and wait.odometry.at(11) == 'odom10'
    assert wait.expire() == [] and wait.deadline is None  # a late timer finds nothing


def test_a_newer_item_releases_the_waiting_one_first():
    wait = OdometryWait(0.05)
    wait.add_odometry(10, 'odom10')
    wait.offer(11, 'scan11', wall=1.0)
    assert wait.offer(12, 'scan12', wall=2.0) == ['scan11']  # goes with what is there; scan12 waits now
    assert wait.deadline == 2.05
    assert wait.add_odometry(12, 'odom12') == ['scan12']
