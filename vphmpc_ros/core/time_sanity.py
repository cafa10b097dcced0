"""Time sanity and episode boundaries of the controller nodes (beyond the paper): which stamps a node believes, and
when it begins a new episode, dropping every piece of state it holds.

- A message stamped more than a tolerance ahead of the node clock cannot be data of now: a sensor on a machine
  whose clock is set wrong, a stamp in another time base, a message of an episode before a simulator reset. It is
  rejected (:func:`stamp_ahead`) before it reaches any buffer, so it can never block the later messages (a stamp
  an hour ahead, kept, would be "newer" than every message of the next hour).
- A node begins a new episode (:class:`EpisodeWatch`) when its clock goes back (a simulator reset, a bag played in a
  loop: every stamp it holds is then of another time) or when the episode id of ``sim/episode`` changes after one
  has been seen (the first id a node sees is the episode it starts in: its state is fresh already).

Pure: no clock is read here, times are passed in, in any one unit (the nodes use integer nanoseconds).
"""

from __future__ import annotations

import enum


def stamp_ahead(stamp, now, tolerance) -> bool:
    """True when ``stamp`` lies more than ``tolerance`` ahead of the clock reading ``now`` (all in one unit)."""
    return stamp - now > tolerance


EPISODE_RUNNING = 'running'  # sim/episode's state while an episode runs (every other state: it ended)


class EpisodeTrigger(enum.Enum):
    """Why a node begins a new episode."""

    CLOCK_BACK = 'clock_back'  # the node clock went back
    NEW_EPISODE = 'new_episode'  # sim/episode carries another episode id


class EpisodeWatch:
    """Decides when a new episode begins, from the node clock and the episode ids; counts the triggers.

    Feed it every clock reading of the node (:meth:`clock`, before the reading is used) and every episode id
    (:meth:`episode`); a true answer means: drop every piece of state now. A simulator reset usually trips both,
    the id first (it is published before the clock of the new episode), then the clock: two resets, of which the
    second finds nothing to drop. It also follows how sim/episode says the episode stands (:meth:`ended`), so that a
    node reports once at its end.
    """

    def __init__(self) -> None:
        self.episode_id: int | None = None  # the last id seen on sim/episode; None: none yet (a real robot)
        self.last_now = None  # the latest clock reading fed in
        self.triggers = dict.fromkeys(EpisodeTrigger, 0)  # how many times each began an episode
        self.state = EPISODE_RUNNING  # how sim/episode says the episode stands (a real robot: running throughout)

    def clock(self, now) -> bool:
        """A clock reading; True when it is earlier than the latest one: the clock went back."""
        went_back = self.last_now is not None and now < self.last_now
        self.last_now = now
        if went_back:
            self.triggers[EpisodeTrigger.CLOCK_BACK] += 1
            self.state = EPISODE_RUNNING
        return went_back

    def episode(self, episode_id: int) -> bool:
        """An episode id from ``sim/episode``; True when it differs from the previous one (not for the first)."""
        new = self.episode_id is not None and episode_id != self.episode_id
        self.episode_id = episode_id
        if new:
            self.triggers[EpisodeTrigger.NEW_EPISODE] += 1
            self.state = EPISODE_RUNNING
        return new

    def ended(self, state: str) -> bool:
        """A state from ``sim/episode``; True when it changed to an end (any state but running): the final report."""
        changed, self.state = state != self.state, state
        return changed and state != EPISODE_RUNNING

    def diagnostic_values(self) -> list[tuple[str, object]]:
        """The /diagnostics key-value pairs: the episode id ('none' without sim/episode) and the triggers."""
        return [
            ('episode', 'none' if self.episode_id is None else self.episode_id),
            ('episode_resets', sum(self.triggers.values())),
            *((f'episode_resets_{trigger.value}', n) for trigger, n in self.triggers.items()),
        ]
