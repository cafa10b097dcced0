"""mpc_node's input pairing as a pure state machine: events in (status, heading, scan, odometry, clock), actions out.

The README's topic contract, as rules (each tested in ``test/unit/test_pairing.py``):

1. vph_node publishes one status per scan, stamped with the scan, and, only when it is ``ok``, a desired heading of
   the same stamp. Messages of one stamp are joined by exact stamp, in any order; the last to arrive completes the
   set. What a status needs depends on the controller's family (:mod:`vphmpc_ros.core.registry`):

   - heading family: an ``ok`` status needs its heading and its scan (the path check); a ``blocked`` one nothing
     (the controller brakes or reverses);
   - scan family: an ``ok`` or ``blocked`` status needs its scan (VPH+ finding no direction does not stop a
     baseline);
   - any other state (``no_goal``, ``goal_reached``, ``scan_stale``, ``no_odom``, ``clock_ahead``) brakes, with the
     state as reason.

2. Every status is answered exactly once, by a :class:`Solve` or a :class:`Brake` carrying its stamp:

   - a status whose inputs have not all arrived brakes (``heading_missing`` or ``scan_missing``) when a newer status
     arrives, or at the first clock tick more than ``watchdog_timeout`` after its arrival;
   - an unreadable status (``report`` None) brakes at once (``bad_status``);
   - a complete set waits for the odometry of its stamp (:class:`~vphmpc_ros.core.stamp_sync.OdometryWait`) until
     it arrives, a newer set is complete, or ``odom_wait`` of wall time has passed (:attr:`InputPairing.odom_deadline`,
     which the caller arms, then :meth:`~InputPairing.odom_wait_over`); it then goes with the newest odometry
     stamped at or before it. No odometry ever: ``no_odom``; none for more than ``watchdog_timeout`` of the node
     clock: ``odom_stale``.
   - inputs of a stamp at or before the newest answered status are dropped; at most ``max_pending`` headings, scans
     and complete inputs wait for their status (the oldest go first).

3. Watchdog (:meth:`~InputPairing.tick`, every sampling period): once a status has arrived, while no status (in the
   heading family: no status or complete heading) has arrived for ``watchdog_timeout``, or no odometry has, one
   :class:`Brake` without a stamp (the caller stamps it "now") per tick. Before the first status: nothing, so the
   vehicle stays at rest and no brake can race the answer to the first scan of a lock-step simulator. Scans alone
   never feed it: they come from the laser and must not hide a dead vph_node.

Times: ``now`` [s] is the node clock (sim time in simulation), ``wall`` [s] a steady clock for ``odom_wait``. Stamps
are exact, totally ordered keys (integer nanoseconds in the node). Headings, scans and odometry are opaque values.
"""

from __future__ import annotations

from dataclasses import dataclass

from vphmpc_ros.core.registry import Family
from vphmpc_ros.core.stamp_sync import OdometryWait
from vphmpc_ros.core.status import VphState, VphStatusReport

MAX_PENDING = 20  # headings, scans and complete inputs kept waiting for their status; older ones are dropped
DRIVES = frozenset({VphState.OK, VphState.BLOCKED})  # states answered with the controller's command
#: The states of each family answered without any input, and the brake reason when a status's input never comes.
UNPAIRED = {Family.HEADING: frozenset({VphState.BLOCKED}), Family.SCAN: frozenset()}
MISSING = {Family.HEADING: 'heading_missing', Family.SCAN: 'scan_missing'}


@dataclass(frozen=True)
class Solve:
    """Answer the status stamped ``stamp`` with the controller's command."""

    stamp: object
    report: VphStatusReport
    heading: float | None  # [rad] the desired heading (heading family, ok status); None otherwise
    scan: object | None  # the scan of the stamp; None for a blocked status of the heading family
    odometry: object  # the newest odometry stamped at or before ``stamp``


@dataclass(frozen=True)
class Brake:
    """Answer the status stamped ``stamp`` with a brake; ``stamp`` None: the watchdog's brake, stamped now."""

    stamp: object | None
    reason: str


@dataclass(frozen=True)
class _Status:
    report: VphStatusReport
    arrived: float  # [s] node clock


#: A complete set waiting for its odometry in :class:`OdometryWait`: (stamp, status, input); the input is None for a
#: status answered without any (:data:`UNPAIRED`).
_Complete = tuple[object, _Status, object]


class InputPairing:
    """The rules of the module docstring for one controller family; every event returns the actions to take now."""

    def __init__(
        self, family: Family, watchdog_timeout: float, odom_wait: float, max_pending: int = MAX_PENDING
    ) -> None:
        self.family = family
        self.watchdog_timeout = watchdog_timeout  # [s] node clock
        self.watchdog_reason = ''  # why the watchdog brakes ('' while the data is fresh), after the last tick
        self._max_pending = max_pending
        self._wait: OdometryWait[_Complete] = OdometryWait(odom_wait)
        self._headings: dict = {}  # stamp -> heading, waiting for the scan of its stamp (heading family)
        self._scans: dict = {}  # stamp -> scan, waiting for the heading of its stamp (heading family)
        self._inputs: dict = {}  # stamp -> complete input, waiting for its status
        self._statuses: dict = {}  # stamp -> _Status, waiting for its input (in arrival order)
        self._answered = None  # stamp of the newest answered status
        self._vph_arrived: float | None = None  # [s] node clock, the last status (or complete heading)
        self._odom_arrived: float | None = None  # [s] node clock, the last odometry

    def set_timeouts(self, watchdog_timeout: float, odom_wait: float) -> None:
        """New ``watchdog_timeout`` and ``odom_wait`` [s], from the next event on."""
        self.watchdog_timeout, self._wait.wait = watchdog_timeout, odom_wait

    @property
    def odom_deadline(self) -> float | None:
        """[s] wall: when the set waiting for its odometry goes without it (call :meth:`odom_wait_over`); None: none
        waits.
        """
        return self._wait.deadline

    # --- events ------------------------------------------------------------------------------------------------

    def status(self, stamp, report: VphStatusReport | None, now: float, wall: float) -> list:
        """A status stamped ``stamp`` (``report`` None: unreadable) arrived at ``now`` [s] (``wall`` [s])."""
        self._vph_arrived = now
        actions = self._brake_waiting([k for k in self._statuses if k < stamp])  # a newer scan came, not their input
        if report is None:
            return actions + [self._brake(stamp, 'bad_status')]
        status = _Status(report, now)
        if report.state not in DRIVES:
            self._inputs.pop(stamp, None)
            actions.append(self._brake(stamp, report.state.value))
        elif report.state in UNPAIRED[self.family]:
            self._inputs.pop(stamp, None)
            actions += self._complete(stamp, status, None, now, wall)
        elif stamp in self._inputs:
            actions += self._complete(stamp, status, self._inputs.pop(stamp), now, wall)
        else:
            self._statuses[stamp] = status
        return actions

    def heading(self, stamp, heading: float, now: float, wall: float) -> list:
        """A desired heading [rad] stamped ``stamp`` (heading family only)."""
        if self.family is not Family.HEADING:
            raise ValueError(f'a desired heading is no input of the {self.family.value} family')
        scan = self._scans.pop(stamp, None)
        if scan is None:
            self._keep(self._headings, stamp, heading)
            return []
        return self._input(stamp, (heading, scan), now, wall)

    def scan(self, stamp, scan, now: float, wall: float) -> list:
        """A scan stamped ``stamp``."""
        if self.family is Family.SCAN:
            return self._input(stamp, scan, now, wall)
        heading = self._headings.pop(stamp, None)
        if heading is None:
            self._keep(self._scans, stamp, scan)
            return []
        return self._input(stamp, (heading, scan), now, wall)

    def odometry(self, stamp, odometry, now: float) -> list:
        """An odometry sample stamped ``stamp`` arrived at ``now`` [s]."""
        self._odom_arrived = now
        return [self._answer(*item, now) for item in self._wait.add_odometry(stamp, odometry)]

    def odom_wait_over(self, now: float) -> list:
        """The :attr:`odom_deadline` passed: the waiting set goes with the odometry there is."""
        return [self._answer(*item, now) for item in self._wait.expire()]

    def tick(self, now: float) -> list:
        """The watchdog, at ``now`` [s]: brake overdue statuses, and once a status has arrived, brake while data is
        missing (:attr:`watchdog_reason`).
        """
        actions = self._brake_waiting([k for k, s in self._statuses.items() if now - s.arrived > self.watchdog_timeout])
        self.watchdog_reason = self._missing_data(now)
        if self.watchdog_reason and self._vph_arrived is not None:
            actions.append(Brake(None, 'watchdog'))
        return actions

    # --- the rules ---------------------------------------------------------------------------------------------

    def _input(self, stamp, value, now: float, wall: float) -> list:
        """A complete input of ``stamp``: answer its waiting status, or keep it for the status."""
        if self.family is Family.HEADING:
            self._vph_arrived = now
        status = self._statuses.pop(stamp, None)
        if status is not None:
            return self._complete(stamp, status, value, now, wall)
        if self._answered is None or stamp > self._answered:
            self._keep(self._inputs, stamp, value)
        return []

    def _complete(self, stamp, status: _Status, value, now: float, wall: float) -> list:
        """A status with all it needs: answered once the odometry of its stamp is here (see OdometryWait)."""
        return [self._answer(*item, now) for item in self._wait.offer(stamp, (stamp, status, value), wall)]

    def _answer(self, stamp, status: _Status, value, now: float) -> Solve | Brake:
        if self._odom_arrived is None:
            return self._brake(stamp, 'no_odom')
        if now - self._odom_arrived > self.watchdog_timeout:
            return self._brake(stamp, 'odom_stale')
        self._mark_answered(stamp)
        heading, scan = value if self.family is Family.HEADING and value is not None else (None, value)
        return Solve(stamp, status.report, heading, scan, self._wait.odometry.at(stamp))

    def _brake_waiting(self, stamps: list) -> list:
        """Brake the waiting statuses of ``stamps``, whose input never came."""
        for stamp in stamps:
            del self._statuses[stamp]
        return [self._brake(stamp, MISSING[self.family]) for stamp in stamps]

    def _brake(self, stamp, reason: str) -> Brake:
        self._mark_answered(stamp)
        return Brake(stamp, reason)

    def _mark_answered(self, stamp) -> None:
        self._answered = stamp if self._answered is None else max(self._answered, stamp)
        for old in [k for k in self._inputs if k <= self._answered]:
            del self._inputs[old]

    def _keep(self, waiting: dict, stamp, value) -> None:
        """Keep ``value`` under ``stamp``, dropping the oldest beyond ``max_pending``."""
        waiting[stamp] = value
        for old in sorted(waiting)[: -self._max_pending]:
            del waiting[old]

    def _missing_data(self, now: float) -> str:
        """Why the watchdog brakes ('' when the data is fresh)."""
        timeout = self.watchdog_timeout
        if self._vph_arrived is None:
            return 'no VPH+ data yet'
        if now - self._vph_arrived > timeout:
            return f'no VPH+ status or heading for more than {timeout} s'
        if self._odom_arrived is None:
            return 'no odometry yet'
        if now - self._odom_arrived > timeout:
            return f'no odometry for more than {timeout} s'
        return ''
