"""Pairing a message with the odometry of its moment, by stamp, so that lock-step runs are deterministic.

The simulator publishes ``/odom`` stamped t before the scan stamped t, but DDS delivers topics independently: a
node may see scan(t) before odom(t). Taking "the latest odometry" would then sometimes pair scan(t) with odom(t - T)
and make two runs of the same scenario differ. :class:`OdometryBuffer` keeps the recent odometry by stamp and answers
"the newest sample not after t", and whether a sample at or after t has arrived yet (only then is the answer final).
"""

from __future__ import annotations

import bisect
from typing import Generic, TypeVar

T = TypeVar('T')


class OdometryBuffer(Generic[T]):
    """The last ``capacity`` samples, ordered by stamp [s]."""

    def __init__(self, capacity: int = 64) -> None:
        self._capacity = capacity
        self._stamps: list[float] = []
        self._values: list[T] = []

    def __len__(self) -> int:
        return len(self._stamps)

    def add(self, stamp: float, value: T) -> None:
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
        """The newest sample, or None."""
        return self._values[-1] if self._values else None

    @property
    def newest_stamp(self) -> float | None:
        """Stamp of the newest sample [s], or None."""
        return self._stamps[-1] if self._stamps else None

    def covers(self, stamp: float) -> bool:
        """True once a sample stamped at or after ``stamp`` has arrived: :meth:`at` is then final for it."""
        return bool(self._stamps) and self._stamps[-1] >= stamp

    def at(self, stamp: float) -> T | None:
        """The newest sample stamped at or before ``stamp``; the oldest one when all are newer; None when empty."""
        if not self._stamps:
            return None
        i = bisect.bisect_right(self._stamps, stamp)
        return self._values[max(i - 1, 0)]

    def clear(self) -> None:
        """Forget every sample (e.g. when the clock jumps back)."""
        self._stamps.clear()
        self._values.clear()
