"""Pairing a message with the odometry of its moment, by stamp, so that lock-step runs are deterministic.

The simulator publishes ``/odom`` stamped t before the scan stamped t, but DDS delivers topics independently: a
node may see scan(t) before odom(t). Taking "the latest odometry" would then sometimes pair scan(t) with odom(t - T)
and make two runs of the same scenario differ. :class:`OdometryBuffer` keeps the recent odometry by stamp and answers
"the newest sample not after t", and whether a sample at or after t has arrived yet (only then is the answer final).
:class:`OdometryWait` holds back the one item (vph_node: a scan; mpc_node: a status and its inputs) whose odometry is
still in flight, at most until a deadline on the wall clock.

Stamps are any totally ordered numbers; the nodes use exact integer nanoseconds
(:func:`vphmpc_ros.ros.conversions.stamp_to_ns`). Pure: no clock is read here, times are passed in.
"""

from __future__ import annotations

import bisect
from typing import Generic, TypeVar

T = TypeVar('T')
Item = TypeVar('Item')


class OdometryBuffer(Generic[T]):
    """The last ``capacity`` samples, ordered by stamp."""

    def __init__(self, capacity: int = 64) -> None:
        self._capacity = capacity
        self._stamps: list = []
        self._values: list[T] = []

    def __len__(self) -> int:
        return len(self._stamps)

    def add(self, stamp, value: T) -> None:
        """Insert a sample (out-of-order arrivals are placed by stamp; an equal stamp replaces)."""
        i = bisect.bisect_left(self._stamps, stamp)
        if i < len(self._stamps) and self._stamps[i] == stamp:
            self._values[i] = value
        else:
            self._stamps.insert(i, stamp)
            self._values.insert(i, value)
        if len(self._stamps) > self._capacity:
            del self._stamps[0], self._values[0]

    @property
    def newest(self) -> T | None:
        """The sample of the newest stamp, or None."""
        return self._values[-1] if self._values else None

    def covers(self, stamp) -> bool:
        """True once a sample stamped at or after ``stamp`` has arrived: :meth:`at` is then final for it."""
        return bool(self._stamps) and self._stamps[-1] >= stamp

    def at(self, stamp) -> T | None:
        """The newest sample stamped at or before ``stamp``; the oldest one when all are newer; None when empty."""
        if not self._stamps:
            return None
        i = bisect.bisect_right(self._stamps, stamp)
        return self._values[max(i - 1, 0)]


class OdometryWait(Generic[Item]):
    """At most one item waiting for the odometry of its stamp, over an :class:`OdometryBuffer` (:attr:`odometry`).

    An item offered with stamp t is released at once when the buffer :meth:`~OdometryBuffer.covers` t, or holds no
    odometry at all (then waiting would not help); else it waits until odometry covering t arrives, a newer item is
    offered (the waiting one goes first, with what is there), or its :attr:`deadline` passes: ``wait`` [s] after the
    offer on the wall clock of the caller, who arms a timer for it and calls :meth:`expire`. Every method returns the
    items released, in order; their odometry is ``odometry.at(t)``.
    """

    def __init__(self, wait: float, capacity: int = 64) -> None:
        self.wait = wait  # [s] wall
        self.odometry: OdometryBuffer = OdometryBuffer(capacity)
        self._waiting: tuple[object, Item] | None = None  # (stamp, item)
        self.deadline: float | None = None  # [s] wall clock of the caller; None while nothing waits

    def offer(self, stamp, item: Item, wall: float) -> list[Item]:
        """An item stamped ``stamp``, offered at ``wall`` [s]."""
        released = self.expire()
        if len(self.odometry) == 0 or self.odometry.covers(stamp):
            return released + [item]
        self._waiting, self.deadline = (stamp, item), wall + self.wait
        return released

    def add_odometry(self, stamp, value) -> list[Item]:
        """An odometry sample stamped ``stamp``; releases the waiting item once its odometry is here."""
        self.odometry.add(stamp, value)
        if self._waiting is not None and self.odometry.covers(self._waiting[0]):
            return self.expire()
        return []

    def expire(self) -> list[Item]:
        """Release the waiting item now (its deadline passed), with the odometry there is."""
        waiting, self._waiting, self.deadline = self._waiting, None, None
        return [] if waiting is None else [waiting[1]]
