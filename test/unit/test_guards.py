"""The guards of vphmpc beyond the paper (vphmpc_ros/core/guards.py): the path check against the scans and the
reversing recovery, around the MPC, through the controller interface. Scans are hand-built; expected values come
from the manta's geometry (0.9 m x 0.45 m body, 0.15 m behind the rear axle, laser 0.75 m ahead of it)."""

import math

import numpy as np
import pytest

from vphmpc_ros.core.control import CommandSource, ControlInputs
from vphmpc_ros.core.controllers import build_controller
from vphmpc_ros.core.guards import GuardedController
from vphmpc_ros.core.mpc import MpcController, params_for_vehicle
from vphmpc_ros.core.status import VphState, VphStatusReport
from vphmpc_ros.core.vehicle import load_vehicle

MANTA = load_vehicle('manta')
ANGLES = np.radians(np.arange(-90.0, 91.0))  # the simulator's 181 beams
FREE = np.full(ANGLES.size, np.inf)


def guarded(**settings):
    return build_controller('vphmpc', params_for_vehicle(MANTA, **settings), MANTA)


def ok(stamp, pose=(0.0, 0.0, 0.0), heading=0.0, ranges=FREE, steering=0.0):
    """An ok status (10 m free, goal 20 m away) with its desired heading [rad] and scan."""
    status = VphStatusReport(VphState.OK, stamp, free_distance=10.0, goal_distance=20.0)
    return ControlInputs(stamp, pose, 0.0, steering, status, heading, (np.asarray(ranges, dtype=float), ANGLES))


def blocked(stamp, pose=(0.0, 0.0, 0.0), goal_bearing=math.nan):
    status = VphStatusReport(VphState.BLOCKED, stamp, goal_bearing=goal_bearing)
    return ControlInputs(stamp, pose, 0.0, 0.0, status)


def beam_ahead(distance):
    ranges = FREE.copy()
    ranges[90] = distance  # the beam at 0 deg
    return ranges


def wall_ahead(x):
    """A wall across the way at world x [m], seen from a vehicle at the origin facing +x: r = (x - 0.75) / cos a."""
    return np.where(np.abs(ANGLES) < math.radians(80), (x - MANTA.laser_x) / np.cos(ANGLES), np.inf)


def test_a_point_ahead_limits_the_speed_to_stop_before_the_body_touches_it():
    # One beam straight ahead at 0.3 m: a point 0.75 + 0.3 = 1.05 m ahead of base_link. The front body disc
    # (centre 0.6 m, radius hypot(0.15, 0.225) + 0.05 = 0.3204 m) reaches it once base_link has moved 0.1296 m;
    # the straight checked path has poses every 0.05 m (v_r = 1 m/s, T = 0.05 s): last free 0.10 m, so
    # v = sqrt(2 * 0.5 m/s^2 * 0.10 m) = 0.3162 m/s.
    result = guarded().step(ok(1.0, ranges=beam_ahead(0.3)))
    assert result.source is CommandSource.MPC
    assert result.path_free_length == pytest.approx(0.10, abs=1e-9)
    assert result.command.speed == pytest.approx(math.sqrt(0.1), abs=1e-9)
    # the predicted path is the plan at the commanded speed: poses sqrt(0.1) * 0.05 m apart
    steps = np.linalg.norm(np.diff(result.predicted[:, :2], axis=0), axis=1)
    np.testing.assert_allclose(steps, math.sqrt(0.1) * 0.05, rtol=1e-9)
    # slower than the measured 0 m/s? no: the acceleration limit stays the vehicle's acceleration
    assert result.command.acceleration == MANTA.max_acceleration


def test_the_points_of_earlier_scans_are_remembered():
    controller = guarded()
    controller.step(ok(1.0, ranges=beam_ahead(0.3)))
    later = controller.step(ok(1.05))  # the next scan sees nothing: the point is still there
    assert later.command.speed == pytest.approx(math.sqrt(0.1), abs=1e-9)


def test_without_the_path_check_the_scan_does_not_limit_the_speed():
    result = guarded(path_check=False).step(ok(1.0, ranges=beam_ahead(0.3)))
    assert result.command.speed == 1.0 and result.path_free_length == math.inf


def test_a_failed_solve_is_the_mpcs_fallback_unguarded():
    result = guarded(max_iterations=1).step(ok(1.0, heading=math.radians(45), ranges=beam_ahead(0.3)))
    assert result.source is CommandSource.FALLBACK
    # half the speed law's v_r cos 45 deg: not limited by the point ahead
    assert result.command.speed == pytest.approx(0.5 * math.cos(math.radians(45)))


def test_predicted_contact_stops_the_ugv_before_it_and_then_it_reverses():
    # A wall across x = 1.5 m: the front disc touches it when base_link is at 1.5 - 0.6 - 0.3204 = 0.5796 m; the
    # checked path at v_r = 1 m/s has poses every 0.05 m, the last free one at 0.55 m.
    controller = guarded(path_deceleration=0.5, recovery_delay=0.5, recovery_speed=0.3, recovery_distance=0.4)
    first = controller.step(ok(0.0, ranges=wall_ahead(1.5)))
    assert first.path_free_length == pytest.approx(0.55, abs=1e-6)
    assert first.command.speed == pytest.approx(math.sqrt(2 * 0.5 * 0.55), abs=1e-6)
    # base_link at 0.58 m: already touching -> speed 0; stuck for 0.5 s of stamps -> reverse. The wanted turn is to
    # the left (m = +0.3 rad): reverse with the steering moving to the right, one rate step
    at_wall = (0.58, 0.0, 0.0)
    seen = np.where(np.abs(ANGLES) < math.radians(80), (1.5 - 0.58 - MANTA.laser_x) / np.cos(ANGLES), np.inf)
    results = [controller.step(ok(t, at_wall, 0.3, seen)) for t in np.arange(0.05, 0.6, 0.05)]
    assert all(r.command.speed == 0.0 for r in results[:-1])
    assert results[-1].source is CommandSource.RECOVERY and results[-1].command.speed == -0.3
    assert results[-1].command.steering_angle == pytest.approx(-controller.params.max_steering_step)
    # it keeps reversing until 0.4 m from where it started, even with a free scan, then drives forward again
    assert controller.step(ok(0.6, (0.3, 0.0, 0.0))).command.speed < 0.0
    again = controller.step(ok(0.65, (0.17, 0.0, 0.0)))
    assert again.source is CommandSource.MPC and again.command.speed > 0.0


def test_blocked_scans_brake_then_reverse_turning_away_from_the_goal_side():
    controller = guarded(recovery_delay=0.2)
    results = [controller.step(blocked(t, goal_bearing=-1.0)) for t in (0.0, 0.1, 0.2)]
    assert [r.source for r in results] == [CommandSource.BRAKE, CommandSource.BRAKE, CommandSource.RECOVERY]
    assert results[0].solver_status == 'blocked'
    assert results[-1].command.steering_angle > 0.0  # goal to the right: reverse steering left
    never = guarded(recovery_delay=0.2, recovery_distance=0.0)  # 0 m: the recovery is off
    assert all(never.step(blocked(t)).source is CommandSource.BRAKE for t in (0.0, 0.2, 5.0))


def test_vph_only_has_no_guards():
    controller = build_controller('vph_only', params_for_vehicle(MANTA, recovery_delay=0.2), MANTA)
    assert controller.step(ok(1.0, ranges=beam_ahead(0.3))).command.speed == 1.0  # no path check
    assert all(controller.step(blocked(t)).source is CommandSource.BRAKE for t in (0.0, 0.2, 5.0))  # no recovery


def test_any_free_length_function_can_replace_the_discs():
    calls = []

    def contact_after_32_cm(poses, points, receding=False):  # a body that meets something 0.32 m along any path
        calls.append((len(poses), receding))
        return math.inf if receding else 0.32

    controller = GuardedController(MpcController(params_for_vehicle(MANTA)), contact_after_32_cm, MANTA.laser_x)
    # v = sqrt(2 * 0.5 m/s^2 * 0.32 m) = 0.5657 m/s, along the MPC's N_p + 1 = 31 poses checked at v_r
    assert controller.step(ok(1.0)).command.speed == pytest.approx(math.sqrt(0.32), abs=1e-12)
    assert calls == [(31, False)]
