"""The VPH+ status report that travels from vph_node to the controller on ``/vph/status``."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass


class VphState(enum.Enum):
    """What vph_node could make of one scan (the ``message`` of the ``/vph/status`` DiagnosticStatus)."""

    OK = 'ok'  # a desired heading was published with the same stamp
    BLOCKED = 'blocked'  # no direction has C > 0: stop
    NO_GOAL = 'no_goal'  # no goal received yet
    NO_ODOM = 'no_odom'  # no odometry received yet
    SCAN_STALE = 'scan_stale'  # no scan newer than scan_timeout
    GOAL_REACHED = 'goal_reached'  # within the goal tolerance: stop
    CLOCK_AHEAD = 'clock_ahead'  # the scan is stamped ahead of the node clock (core/time_sanity.py): rejected, stop
    STUCK = 'stuck'  # beyond the paper: recoveries at one place did not get the UGV out: stop for the episode
    UNKNOWN_FRAME = 'unknown_frame'  # the scan's frame has no laser pose (core.laser_pose): not used, stop
    BAD_SCAN = 'bad_scan'  # the scan's header is inconsistent (``reason`` names the field): stop


@dataclass(frozen=True)
class VphStatusReport:
    """One ``/vph/status`` report. Distances [m], angles [rad]; NaN where a value is unknown."""

    state: VphState
    stamp: float  # [s] stamp of the scan it answers (0 for timer reports)
    free_distance: float = 0.0  # [m] reachable distance D along the chosen direction, 0 when none
    goal_distance: float = math.nan  # [m] from P_r (VPH+ origin, by default the body centre) to the goal
    desired_heading: float = math.nan  # [rad] odom frame
    goal_bearing: float = math.nan  # [rad] vehicle frame, seen from P_r
    heading_free_distance: float = math.inf  # [m] D straight ahead (where the UGV goes until it has turned to m)
    subgoal_bearing: float = math.nan  # [rad] vehicle frame, from P_r: the local planner's sub-goal; NaN without one
    way_behind: bool = False  # beyond the paper: the sub-goal is no direction to drive to forward (core.recovery)
    reference_path: tuple[tuple[float, float, float], ...] = ()  # beyond the paper: base_link poses (x [m], y [m],
    #   yaw [rad], odom frame) of the kinematic path to follow from the UGV's place on (core.kinematic_path); () none
    reason: str = ''  # why the state (bad_scan: the field of the header that is wrong); '' when it says itself
