"""mpc_node's pairing rules (vphmpc_ros/core/pairing.py) on hand-built event sequences: which status is answered
when, with what, and the watchdog. Stamps are integers, times [s] are given (node clock ``now``, steady ``wall``)."""

import itertools
import random

import pytest

from vphmpc_ros.core.pairing import MAX_PENDING, Brake, InputPairing, Solve
from vphmpc_ros.core.registry import Family
from vphmpc_ros.core.status import VphState, VphStatusReport

TIMEOUT = 0.3  # [s] watchdog_timeout
WAIT = 0.05  # [s] odom_wait
HEADING = 0.5  # [rad]
SCAN = ('ranges', 'angles')
LATER = 1000  # stamp of odometry newer than every status here: the odometry of each is final at once


def report(stamp, state=VphState.OK):
    return VphStatusReport(state, float(stamp))


def pairing(family=Family.HEADING):
    return InputPairing(family, TIMEOUT, WAIT)


def with_odometry(family=Family.HEADING, stamp=LATER, now=0.0):
    p = pairing(family)
    assert p.odometry(stamp, f'odom{stamp}', now) == []
    return p


def answers(actions):
    """(stamp, reason or 'solve') of each action."""
    return [(a.stamp, 'solve' if isinstance(a, Solve) else a.reason) for a in actions]


# --- what a status needs, and exactly one answer ---------------------------------------------------------------


@pytest.mark.parametrize('order', list(itertools.permutations(('status', 'heading', 'scan'))), ids='-'.join)
def test_an_ok_status_is_solved_once_its_heading_and_scan_are_here_in_any_order(order):
    p = with_odometry()
    events = {
        'status': lambda: p.status(1, report(1), 0.01, 0.0),
        'heading': lambda: p.heading(1, HEADING, 0.01, 0.0),
        'scan': lambda: p.scan(1, SCAN, 0.01, 0.0),
    }
    results = [events[name]() for name in order]
    assert results[0] == [] and results[1] == []  # nothing before the last of the three
    (solve,) = results[2]
    assert solve == Solve(1, report(1), HEADING, SCAN, f'odom{LATER}')


def test_a_blocked_status_of_the_heading_family_is_solved_alone():
    p = with_odometry()
    (solve,) = p.status(1, report(1, VphState.BLOCKED), 0.0, 0.0)
    assert (solve.heading, solve.scan, solve.report.state) == (None, None, VphState.BLOCKED)


@pytest.mark.parametrize('state', [VphState.NO_GOAL, VphState.GOAL_REACHED, VphState.SCAN_STALE, VphState.NO_ODOM])
def test_states_that_do_not_drive_brake_with_the_state_as_reason(state):
    for family in Family:
        p = with_odometry(family)
        p.scan(1, SCAN, 0.0, 0.0)
        assert answers(p.status(1, report(1, state), 0.0, 0.0)) == [(1, state.value)]
        assert answers(p.tick(0.05)) == []  # answered once: nothing left to answer


def test_a_status_whose_heading_never_comes_brakes_when_a_newer_one_arrives():
    p = with_odometry()
    assert p.status(1, report(1), 0.0, 0.0) == []  # its heading and scan never come
    p.heading(2, HEADING, 0.05, 0.0)
    p.scan(2, SCAN, 0.05, 0.0)
    assert answers(p.status(2, report(2), 0.05, 0.0)) == [(1, 'heading_missing'), (2, 'solve')]  # in stamp order


def test_a_status_whose_heading_is_overdue_brakes_at_the_first_tick_after_the_timeout():
    p = with_odometry()
    p.status(1, report(1), 0.0, 0.0)
    p.heading(2, HEADING, 0.2, 0.2)
    p.scan(2, SCAN, 0.2, 0.2)  # VPH+ data at 0.2 s (the status of stamp 2 is still in flight)
    p.odometry(2, 'odom2', 0.2)
    assert answers(p.tick(0.3)) == []  # 0.3 s after its arrival: not more than the timeout yet
    assert answers(p.tick(0.35)) == [(1, 'heading_missing')]


def test_an_unreadable_status_brakes_at_once_after_the_older_waiting_ones():
    p = with_odometry()
    p.status(1, report(1), 0.0, 0.0)
    assert answers(p.status(2, None, 0.05, 0.0)) == [(1, 'heading_missing'), (2, 'bad_status')]


def test_without_odometry_or_with_stale_odometry_a_status_brakes():
    p = pairing()
    assert answers(p.status(1, report(1, VphState.BLOCKED), 0.0, 0.0)) == [(1, 'no_odom')]
    p.odometry(LATER, 'odom', 0.0)
    assert answers(p.status(2, report(2, VphState.BLOCKED), TIMEOUT, 0.0)) == [(2, 'solve')]  # 0.3 s: still fresh
    assert answers(p.status(3, report(3, VphState.BLOCKED), 0.31, 0.0)) == [(3, 'odom_stale')]


def test_inputs_of_an_answered_stamp_are_dropped():
    p = with_odometry()
    p.status(2, report(2, VphState.BLOCKED), 0.0, 0.0)  # answered: stamp 2
    p.heading(1, HEADING, 0.0, 0.0)
    p.scan(1, SCAN, 0.0, 0.0)  # complete, but older than the answered status: dropped
    assert p.status(1, report(1), 0.01, 0.0) == []  # a late status of stamp 1 finds no input
    assert answers(p.tick(0.35)) == [(1, 'heading_missing'), (None, 'watchdog')]


def test_at_most_max_pending_headings_wait_for_their_scans():
    p = with_odometry()
    for stamp in range(1, MAX_PENDING + 2):
        p.heading(stamp, HEADING, 0.0, 0.0)
    p.status(1, report(1), 0.0, 0.0)
    assert p.scan(1, SCAN, 0.0, 0.0) == []  # the oldest heading was dropped: the scan waits for it in vain
    p.status(2, report(2), 0.0, 0.0)
    assert answers(p.scan(2, SCAN, 0.0, 0.0)) == [(2, 'solve')]


@pytest.mark.parametrize('family', list(Family))
def test_every_status_is_answered_exactly_once_whatever_the_arrival_order(family):
    # 30 scans; vph_node says ok for most, blocked or goal_reached for some; some headings and scans are lost;
    # DDS delivers each topic in order but interleaves the topics (odometry too) at random
    rng = random.Random(4)
    for _ in range(20):
        p = pairing(family)
        topics = {'status': [], 'heading': [], 'scan': [], 'odometry': []}
        for stamp in range(1, 31):
            state = rng.choice([VphState.OK] * 6 + [VphState.BLOCKED, VphState.GOAL_REACHED])
            topics['status'].append((stamp, state))
            if state is VphState.OK and rng.random() > 0.1 and family is Family.HEADING:
                topics['heading'].append((stamp, HEADING))
            if rng.random() > 0.1:
                topics['scan'].append((stamp, SCAN))
            topics['odometry'].append((stamp, f'odom{stamp}'))
        actions, now = [], 0.0
        while any(topics.values()):
            name = rng.choice([n for n, queue in topics.items() if queue])
            stamp, value = topics[name].pop(0)
            now += 0.01
            if name == 'status':
                actions += p.status(stamp, report(stamp, value), now, now)
            elif name == 'odometry':
                actions += p.odometry(stamp, value, now)
            else:
                actions += getattr(p, name)(stamp, value, now, now)
            if p.odom_deadline is not None and now >= p.odom_deadline:
                actions += p.odom_wait_over(now)
            if rng.random() < 0.2:
                actions += p.tick(now)
        actions += p.odom_wait_over(now) + p.tick(now + 1.0)
        answered = sorted(a.stamp for a in actions if a.stamp is not None)
        assert answered == list(range(1, 31))


# --- the odometry of the stamp -----------------------------------------------------------------------------------


def test_a_pair_that_overtakes_its_odometry_waits_for_it():
    p = with_odometry(stamp=0)
    p.heading(1, HEADING, 0.0, 10.0)
    p.scan(1, SCAN, 0.0, 10.0)
    assert p.status(1, report(1), 0.0, 10.0) == []  # odometry of stamp 1 still in flight
    assert p.odom_deadline == pytest.approx(10.0 + WAIT)
    (solve,) = p.odometry(1, 'odom1', 0.01)
    assert solve.odometry == 'odom1' and p.odom_deadline is None


def test_after_odom_wait_a_pair_goes_with_the_newest_older_odometry():
    p = with_odometry(stamp=0)
    p.status(1, report(1, VphState.BLOCKED), 0.0, 0.0)
    (solve,) = p.odom_wait_over(0.06)
    assert solve.odometry == 'odom0'
    assert p.odom_wait_over(0.07) == []


def test_a_newer_complete_pair_releases_the_waiting_one_first():
    p = with_odometry(stamp=0)
    p.status(1, report(1, VphState.BLOCKED), 0.0, 0.0)
    (older,) = p.status(2, report(2, VphState.BLOCKED), 0.05, 0.05)
    assert (older.stamp, older.odometry) == (1, 'odom0')
    assert p.odom_deadline == pytest.approx(0.05 + WAIT)  # stamp 2 waits now


def test_a_waiting_pair_brakes_when_its_odometry_went_stale_meanwhile():
    p = with_odometry(stamp=0, now=0.0)
    p.status(1, report(1, VphState.BLOCKED), 0.0, 0.0)
    assert answers(p.odom_wait_over(0.31)) == [(1, 'odom_stale')]


# --- the watchdog ------------------------------------------------------------------------------------------------


def test_before_the_first_status_the_watchdog_is_silent():
    p = pairing()
    assert p.tick(5.0) == [] and p.watchdog_reason == 'no VPH+ data yet'


def test_the_watchdog_brakes_while_statuses_or_odometry_stop_and_releases_when_they_return():
    p = with_odometry()
    p.status(1, report(1, VphState.BLOCKED), 0.0, 0.0)
    assert p.tick(0.1) == [] and p.watchdog_reason == ''
    for now in (0.35, 0.4):  # no status for more than 0.3 s: one brake per tick
        assert p.tick(now) == [Brake(None, 'watchdog')]
    assert p.watchdog_reason == f'no VPH+ status or heading for more than {TIMEOUT} s'
    p.status(2, report(2, VphState.BLOCKED), 0.45, 0.0)  # statuses return, odometry is 0.45 s old
    assert p.tick(0.45) == [Brake(None, 'watchdog')]
    assert p.watchdog_reason == f'no odometry for more than {TIMEOUT} s'
    p.odometry(2, 'odom2', 0.5)
    assert p.tick(0.5) == [] and p.watchdog_reason == ''


def test_a_status_without_odometry_ever_arms_the_watchdog():
    p = pairing()
    p.status(1, report(1, VphState.GOAL_REACHED), 0.0, 0.0)
    assert p.tick(0.05) == [Brake(None, 'watchdog')] and p.watchdog_reason == 'no odometry yet'


def test_complete_headings_feed_the_watchdog_in_the_heading_family():
    p = with_odometry()
    p.status(1, report(1, VphState.BLOCKED), 0.0, 0.0)
    p.heading(2, HEADING, 0.25, 0.0)
    p.scan(2, SCAN, 0.25, 0.0)  # a complete heading at 0.25 s, its status not yet here
    p.odometry(2, 'odom2', 0.25)
    assert p.tick(0.4) == []


# --- the scan family -------------------------------------------------------------------------------------------


@pytest.mark.parametrize('state', [VphState.OK, VphState.BLOCKED])
def test_in_the_scan_family_ok_and_blocked_statuses_wait_for_their_scan(state):
    p = with_odometry(Family.SCAN)
    assert p.status(1, report(1, state), 0.0, 0.0) == []
    (solve,) = p.scan(1, SCAN, 0.0, 0.0)
    assert (solve.heading, solve.scan, solve.odometry) == (None, SCAN, f'odom{LATER}')
    assert p.status(2, report(2, state), 0.05, 0.0) == []
    assert answers(p.status(3, report(3, state), 0.1, 0.0)) == [(2, 'scan_missing')]


def test_scans_alone_do_not_feed_the_watchdog():
    # vph_node dies: scans and odometry go on, statuses stop; the scans must not keep the vehicle moving
    p = with_odometry(Family.SCAN)
    p.scan(1, SCAN, 0.0, 0.0)
    p.status(1, report(1), 0.0, 0.0)
    for k in range(2, 10):
        now = 0.05 * k
        p.scan(k, SCAN, now, now)
        p.odometry(k, f'odom{k}', now)
    assert p.tick(0.45) == [Brake(None, 'watchdog')]


def test_a_heading_is_no_input_of_the_scan_family():
    with pytest.raises(ValueError, match='scan family'):
        pairing(Family.SCAN).heading(1, HEADING, 0.0, 0.0)


def test_new_timeouts_apply_from_the_next_event():
    p = with_odometry(stamp=0)
    p.set_timeouts(1.0, 0.2)
    p.status(1, report(1), 0.0, 0.0)
    assert p.tick(0.5) == []  # within the new watchdog timeout
    p.heading(2, HEADING, 0.5, 3.0)
    p.scan(2, SCAN, 0.5, 3.0)
    p.status(2, report(2), 0.5, 3.0)
    assert p.odom_deadline == pytest.approx(3.2)
