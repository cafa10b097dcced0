"""core/time_sanity.py: which stamps are ahead of the clock, and when a new episode begins."""

import pytest

from vphmpc_ros.core.time_sanity import EpisodeTrigger, EpisodeWatch, stamp_ahead

SECOND = 1_000_000_000  # [ns]


@pytest.mark.parametrize(
    'stamp, ahead',
    [
        (100 * SECOND, False),  # now
        (99 * SECOND, False),  # old: stale maybe, but not ahead
        (100 * SECOND + SECOND // 2, False),  # exactly the tolerance ahead: still accepted
        (100 * SECOND + SECOND // 2 + 1, True),  # 1 ns beyond it
        (105 * SECOND, True),  # +5 s
        (3700 * SECOND, True),  # +1 h
    ],
)
def test_a_stamp_is_ahead_only_beyond_the_tolerance(stamp, ahead):
    assert stamp_ahead(stamp, 100 * SECOND, SECOND // 2) is ahead


def test_the_clock_going_back_begins_an_episode_once_per_jump():
    watch = EpisodeWatch()
    assert not watch.clock(0)  # the first reading: nothing to compare with
    assert not watch.clock(5 * SECOND)
    assert not watch.clock(5 * SECOND)  # standing still (lock-step, between steps) is no jump
    assert watch.clock(1)  # back to the start of a new episode
    assert not watch.clock(2)  # and forward from there
    assert watch.clock(0)  # a bag played in a loop, again
    assert watch.triggers == {EpisodeTrigger.CLOCK_BACK: 2, EpisodeTrigger.NEW_EPISODE: 0}


def test_an_episode_id_begins_an_episode_when_it_changes_but_not_when_first_seen():
    watch = EpisodeWatch()
    assert watch.episode_id is None
    assert not watch.episode(3)  # a node started (or restarted) during episode 3: its state is fresh already
    assert not watch.episode(3)  # the same episode, republished every second
    assert watch.episode(4)
    assert watch.episode(0)  # another simulator process: ids start again
    assert watch.episode_id == 0
    assert watch.triggers == {EpisodeTrigger.CLOCK_BACK: 0, EpisodeTrigger.NEW_EPISODE: 2}


def test_the_diagnostic_values_name_the_episode_and_count_the_triggers():
    watch = EpisodeWatch()
    assert dict(watch.diagnostic_values()) == {
        'episode': 'none',
        'episode_resets': 0,
        'episode_resets_clock_back': 0,
        'episode_resets_new_episode': 0,
    }
    watch.episode(0)
    watch.episode(1)
    watch.clock(10)
    watch.clock(0)
    values = dict(watch.diagnostic_values())
    assert (values['episode'], values['episode_resets']) == (1, 2)
    assert (values['episode_resets_clock_back'], values['episode_resets_new_episode']) == (1, 1)


def test_the_end_of_an_episode_is_told_once_and_a_new_episode_runs_again():
    watch = EpisodeWatch()
    assert not watch.ended('running')
    assert watch.ended('reached') and not watch.ended('reached')  # the latched end seen again: once
    assert not watch.episode(0) and watch.state == 'reached'  # the first id seen begins nothing
    assert watch.episode(1) and watch.state == 'running'  # a new episode runs
    assert watch.ended('collision')
    watch.clock(5)
    assert watch.clock(1) and watch.state == 'running'  # so does one after a clock jump back
