"""The guards of vphmpc beyond the paper (vphmpc_ros/core/guards.py): the path check on the body rectangle against
the remembered scan points, and the recovery that retraces the swept path, around the MPC, through the controller
interface. Scans are hand-built; expected values come from the manta's geometry (0.9 m x 0.45 m body, 0.15 m behind
the rear axle, laser 0.75 m ahead of it): with the 0.05 m clearance the checked rectangle is x in [-0.20, 0.80],
|y| <= 0.275 m in base_link."""

import math

import numpy as np
import pytest

from vphmpc_ros.core.control import CommandSource, ControlInputs
from vphmpc_ros.core.controllers import build_controller
from vphmpc_ros.core.footprint import vehicle_footprint
from vphmpc_ros.core.guards import GuardedController, min_turning_radius
from vphmpc_ros.core.mpc import MpcController, params_for_vehicle
from vphmpc_ros.core.obstacle_memory import default_memory_radius
from vphmpc_ros.core.status import VphState, VphStatusReport
from vphmpc_ros.core.vehicle import load_vehicle

MANTA = load_vehicle('manta')
ANGLES = np.radians(np.arange(-90.0, 91.0))  # the simulator's 181 beams
FREE = np.full(ANGLES.size, np.inf)


def guarded(**settings):
    return build_controller('vphmpc', params_for_vehicle(MANTA, **settings), MANTA)


def ok(stamp, pose=(0.0, 0.0, 0.0), heading=0.0, ranges=FREE, steering=0.0, speed=0.0):
    """An ok status (10 m free, goal 20 m away) with its desired heading [rad] and scan."""
    status = VphStatusReport(VphState.OK, stamp, free_distance=10.0, goal_distance=20.0)
    return ControlInputs(stamp, pose, speed, steering, status, heading, (np.asarray(ranges, dtype=float), ANGLES))


def blocked(stamp, pose=(0.0, 0.0, 0.0), steering=0.0):
    status = VphStatusReport(VphState.BLOCKED, stamp)
    return ControlInputs(stamp, pose, 0.0, steering, status)


def beam_ahead(distance):
    ranges = FREE.copy()
    ranges[90] = distance  # the beam at 0 deg
    return ranges


def wall_seen_from(x_wall, x_ugv):
    """A wall across the way at world x [m], seen from base_link at (x_ugv, 0) facing +x: r = (dx - 0.75) / cos a."""
    return np.where(np.abs(ANGLES) < math.radians(80), (x_wall - x_ugv - MANTA.laser_x) / np.cos(ANGLES), np.inf)


def test_a_point_ahead_limits_the_speed_to_stop_before_the_body_touches_it():
    # One beam straight ahead at 0.32 m: a point 0.75 + 0.32 = 1.07 m ahead of base_link. The front edge (0.80 m)
    # reaches it once base_link has moved 0.27 m; the straight checked path has poses every 0.05 m (v_r = 1 m/s,
    # T = 0.05 s): the first touching pose is at 0.30 m, the last free one at 0.25 m, so
    # v = sqrt(2 * 0.5 m/s^2 * 0.25 m) = 0.5 m/s.
    result = guarded().step(ok(1.0, ranges=beam_ahead(0.32)))
    assert result.source is CommandSource.MPC
    assert result.path_free_length == pytest.approx(0.25, abs=1e-9)
    assert result.command.speed == pytest.approx(0.5, abs=1e-9)
    # the predicted path is the plan at the commanded speed: poses 0.5 * 0.05 m apart
    steps = np.linalg.norm(np.diff(result.predicted[:, :2], axis=0), axis=1)
    np.testing.assert_allclose(steps, 0.5 * 0.05, rtol=1e-9)
    assert result.command.acceleration == MANTA.max_acceleration  # speeding up from the measured 0 m/s


def test_a_point_beside_the_path_does_not_stop_the_narrow_body():
    # A point 0.30 m left of the straight path: outside the 0.275 m half width (the three discs of radius 0.32 m
    # centred on the axis would have touched it). Beam at +90 deg... placed by hand: 1.2 m ahead, 0.30 m left of
    # base_link is 0.45 m ahead of the laser at atan2(0.30, 0.45) = 33.69 deg, range hypot = 0.5408 m.
    ranges = FREE.copy()
    angle = math.degrees(math.atan2(0.30, 0.45))
    ranges[90 + round(angle)] = math.hypot(0.45, 0.30) * math.cos(math.radians(angle - round(angle)))
    point_y = ranges[90 + round(angle)] * math.sin(math.radians(round(angle)))
    assert point_y > 0.275  # the hand-placed point really is outside the rectangle's side
    assert guarded().step(ok(1.0, ranges=ranges)).path_free_length == math.inf


def test_points_are_remembered_while_the_ugv_stays_near_them_however_far_it_shuttles():
    controller = guarded()
    controller.step(ok(1.0, ranges=beam_ahead(0.32)))  # the point at x = 1.07 m
    # back and forth over 0.1 m, 40 times: 8 m of odometer in place (the old memory forgot after 3 m)
    stamp = 1.0
    for k in range(80):
        stamp += 0.05
        controller.step(ok(stamp, pose=(0.1 * (k % 2), 0.0, 0.0)))
    later = controller.step(ok(stamp + 0.05))  # the scans see nothing now: the point is still there
    assert later.path_free_length == pytest.approx(0.25, abs=1e-9)


def test_the_memory_radius_is_derived_from_the_kinematics_unless_given():
    params = params_for_vehicle(MANTA)
    footprint = vehicle_footprint(MANTA, params.path_clearance)
    expected = default_memory_radius(
        footprint,
        min_turning_radius(params.wheelbase, params.max_steering_angle),
        params.recovery_max_distance,  # the longest retrace, 2 m
    )
    assert guarded().memory.radius == pytest.approx(expected)
    assert expected == pytest.approx(2.0 + 2 * 0.6 / math.tan(math.radians(30)) + math.hypot(0.8, 0.275))
    assert guarded(memory_radius=7.5).memory.radius == 7.5


def test_without_the_path_check_the_scan_does_not_limit_the_speed():
    result = guarded(path_check=False).step(ok(1.0, ranges=beam_ahead(0.32)))
    assert result.command.speed == 1.0 and result.path_free_length == math.inf


def test_a_failed_solve_is_the_mpcs_fallback_unguarded():
    result = guarded(max_iterations=1).step(ok(1.0, heading=math.radians(45), ranges=beam_ahead(0.32)))
    assert result.source is CommandSource.FALLBACK
    # half the speed law's v_r cos 45 deg: not limited by the point ahead
    assert result.command.speed == pytest.approx(0.5 * math.cos(math.radians(45)))


def drive_to_the_wall(controller, x_wall, until):
    """Drive straight along +x from the origin in 5 cm steps at 1 m/s up to base_link at ``until`` [m]."""
    stamp = 0.0
    for x in np.arange(0.0, until + 1e-9, 0.05):
        controller.step(ok(stamp, (float(x), 0.0, 0.0), ranges=wall_seen_from(x_wall, x), speed=1.0))
        stamp += 0.05
    return stamp


def test_predicted_contact_stops_the_ugv_then_it_retraces_its_path():
    # A wall across x = 1.52 m: the front edge (0.80 m) touches it once base_link is at 0.72 m; the checked path at
    # v_r = 1 m/s has poses every 0.05 m, the first touching one at 0.75 m, the last free one at 0.70 m.
    controller = guarded(path_deceleration=0.5, recovery_delay=0.5, recovery_speed=0.3, recovery_distance=0.5)
    first = controller.step(ok(0.0, ranges=wall_seen_from(1.52, 0.0)))
    assert first.path_free_length == pytest.approx(0.70, abs=1e-6)
    assert first.command.speed == pytest.approx(math.sqrt(2 * 0.5 * 0.70), abs=1e-6)
    stamp = drive_to_the_wall(controller, 1.52, 0.65)  # at 0.65 m the next checked 5 cm are still free
    at_wall = (0.73, 0.0, 0.0)  # touching: speed 0 at rest; after 0.5 s of stamps, the retrace
    times = np.arange(0.0, 0.8, 0.05)
    results = [controller.step(ok(stamp + t, at_wall, 0.3, wall_seen_from(1.52, 0.73))) for t in times]
    sources = [r.source for r in results]
    begins = sources.index(CommandSource.RECOVERY)
    assert times[begins] == pytest.approx(0.5, abs=0.051)  # the first step at least 0.5 s after the first stop
    assert all(r.command.speed == 0.0 for r in results[:begins])
    assert results[begins].command.speed == -0.3
    # the trail runs straight back along y = 0: straight back, whatever VPH+'s heading
    assert results[begins].command.steering_angle == pytest.approx(0.0, abs=1e-12)
    # it keeps reversing until 0.5 m from where it started, even with a free scan, then drives forward again
    assert controller.step(ok(stamp + 0.8, (0.4, 0.0, 0.0))).command.speed < 0.0
    again = controller.step(ok(stamp + 0.85, (0.22, 0.0, 0.0)))
    assert again.source is CommandSource.MPC and again.command.speed > 0.0


def test_the_retrace_goes_on_while_the_status_says_the_way_lies_behind():
    # A straight trail 3 m back along y = 0; the first recovery retraces recovery_distance = 0.5 m, but while the
    # status says way_behind (the local planner's sub-goal where the UGV cannot drive to forward) it goes on, up
    # to recovery_behind_distance = 1.5 m from where it began.
    controller = guarded(recovery_delay=0.5, recovery_distance=0.5, recovery_behind_distance=1.5)
    for x in np.arange(0.0, 3.0 + 1e-9, 0.05):
        controller.trail.add((float(x), 0.0, 0.0))

    def status(stamp, x, behind):
        report = VphStatusReport(VphState.BLOCKED, stamp, way_behind=behind)
        return ControlInputs(stamp, (x, 0.0, 0.0), -0.3, 0.0, report)

    assert controller.step(status(0.0, 3.0, True)).source is CommandSource.BRAKE  # the delay first
    assert controller.step(status(0.5, 3.0, True)).source is CommandSource.RECOVERY
    assert controller.step(status(0.6, 2.3, True)).command.speed == -0.3  # 0.7 m back: past 0.5, the way behind
    assert controller.step(status(0.7, 1.6, True)).command.speed == -0.3  # 1.4 m
    assert controller.step(status(0.8, 1.5, True)).source is CommandSource.BRAKE  # 1.5 m: the limit
    # without way_behind the same retrace ends at 0.5 m
    plain = guarded(recovery_delay=0.5, recovery_distance=0.5, recovery_behind_distance=1.5)
    for x in np.arange(0.0, 3.0 + 1e-9, 0.05):
        plain.trail.add((float(x), 0.0, 0.0))
    plain.step(status(0.0, 3.0, False))
    assert plain.step(status(0.5, 3.0, False)).source is CommandSource.RECOVERY
    assert plain.step(status(0.6, 2.3, False)).source is CommandSource.BRAKE


def test_the_retrace_follows_a_curved_trail_back_within_the_rate_limit():
    # The UGV drove a left arc of radius 2 m (centre (0, 2)): reversing along it needs the same curvature, so the
    # pursuit asks for delta = atan(L / R) = atan(0.6 / 2) = 0.2915 rad (a target on the circle: kappa = 1/R
    # exactly). From the wheels straight, the command is one rate step towards it: 70 deg/s * 0.05 s = 0.0611 rad.
    controller = guarded(recovery_delay=0.0)
    for phi in np.arange(0.0, 0.8 + 1e-9, 0.025):  # 5 cm of arc per step
        controller.trail.add((2.0 * math.sin(phi), 2.0 - 2.0 * math.cos(phi), phi))
    end = (2.0 * math.sin(0.8), 2.0 - 2.0 * math.cos(0.8), 0.8)
    result = controller.step(blocked(10.0, end))
    assert result.source is CommandSource.RECOVERY
    assert result.command.steering_angle == pytest.approx(controller.params.max_steering_step, rel=1e-9)
    steered = controller.step(blocked(10.05, end, steering=math.atan(0.3)))
    assert steered.command.steering_angle == pytest.approx(math.atan(0.3), rel=1e-6)


def test_the_retrace_stops_before_a_remembered_point_in_its_way():
    controller = guarded(recovery_delay=0.0)
    for x in np.arange(0.0, 0.75, 0.05):
        controller.trail.add((float(x), 0.0, 0.0))
    # a point 0.40 m behind base_link at 0.73: the rear edge (-0.20) reaches it after 0.13 m of the checked 0.3 m
    controller.memory.add(np.array([[0.33, 0.0]]), (0.73, 0.0))
    result = controller.step(blocked(1.0, (0.73, 0.0, 0.0)))
    assert result.source is CommandSource.BRAKE and result.solver_status == 'no_way_back'


def test_the_retrace_passes_a_point_within_the_path_clearance_that_the_body_clears():
    # The trail runs straight back along y = 0, base_link 2 mm left of it at x = 0.73 m: the reverse pursuit of the
    # trail point 0.3 m behind asks for delta = atan(0.6 * 2 * 0.002 / 0.3^2) = 1.53 deg, so over the checked 0.3 m
    # the heading turns by at most 0.3 tan(1.53 deg) / 0.6 = 0.0134 rad and the front corner, 0.75 m ahead of the
    # rear axle, swings at most (0.75 + 0.3) * 0.0134 = 1.4 cm sideways. A point 2.3 cm beside the body's left side
    # (y = 0.25 m against 0.227 m) lies within the 5 cm path clearance but stays clear of the body: the retrace goes
    # on. At 1.3 cm (y = 0.24 m) the swing reaches it: refused.
    for beside, retraces in ((0.25, True), (0.24, False)):
        controller = guarded(recovery_delay=0.0)
        for x in np.arange(0.0, 0.75, 0.05):
            controller.trail.add((float(x), 0.0, 0.0))
        controller.memory.add(np.array([[1.3, beside]]), (0.73, 0.002))
        result = controller.step(blocked(1.0, (0.73, 0.002, 0.0)))
        if retraces:
            assert result.source is CommandSource.RECOVERY and result.command.speed == -0.3
        else:
            assert result.source is CommandSource.BRAKE and result.solver_status == 'no_way_back'


def test_without_a_trail_the_recovery_brakes():
    controller = guarded(recovery_delay=0.2)
    results = [controller.step(blocked(t)) for t in np.arange(0.0, 1.0, 0.1)]
    reasons = [r.solver_status for r in results]
    # a recovery at 0.2 s and again every 0.2 s: no trail to retrace, so each is a brake, never a blind reverse
    assert reasons[:2] == ['blocked', 'blocked'] and reasons[2] == 'no_way_back'
    assert all(r.command.speed == 0.0 for r in results)
    never = guarded(recovery_delay=0.2, recovery_distance=0.0)  # 0 m: the recovery is off
    assert all(never.step(blocked(t)).solver_status == 'blocked' for t in (0.0, 0.2, 5.0))


def test_vph_only_has_no_guards():
    controller = build_controller('vph_only', params_for_vehicle(MANTA, recovery_delay=0.2), MANTA)
    assert controller.step(ok(1.0, ranges=beam_ahead(0.32))).command.speed == 1.0  # no path check
    assert all(controller.step(blocked(t)).source is CommandSource.BRAKE for t in (0.0, 0.2, 5.0))  # no recovery


def test_the_guarded_controller_takes_any_footprint():
    # a 2 m long body: from base_link at the origin its front edge (1.8 + 0.05 m) touches the point at 1.07 m now
    params = params_for_vehicle(MANTA)
    long_body = vehicle_footprint(MANTA, 0.05).inflated(0.0)
    long_body = type(long_body)(long_body.rear, 1.85, long_body.half_width)
    controller = GuardedController(MpcController(params), long_body, MANTA.laser_x)
    assert controller.step(ok(1.0, ranges=beam_ahead(0.32))).command.speed == 0.0


# A point beside the body's right side: base_link at (0.7, 0), the point at (1.0, -0.25) is 0.30 m ahead of the rear
# axle and 0.25 m right of the centre line: 2.5 cm outside the 0.225 m half-width, 2.5 cm inside the checked
# 0.275 m (within the clearance, not touching). The laser (0.75 m ahead) cannot see it; the memory holds it.
BESIDE_POSE = (0.7, 0.0, 0.0)
BESIDE_POINT = np.array([[1.0, -0.25]])


def beside(**settings):
    controller = guarded(**settings)
    controller.memory.add(BESIDE_POINT, BESIDE_POSE[:2])
    return controller


def test_a_point_already_within_the_clearance_does_not_stop_a_ugv_that_drives_along_it():
    # Straight ahead the point stays 0.25 m from the centre line while it moves back along the side and out past the
    # rear edge: never deeper than now, so no contact and the full MPC speed.
    result = beside().step(ok(1.0, pose=BESIDE_POSE))
    assert result.path_free_length == math.inf
    assert result.command.speed > 0.0
    # without the receding rule it is a contact at the first pose: free length 0, the UGV stays where it is
    stopped = beside(path_receding=False).step(ok(1.0, pose=BESIDE_POSE))
    assert stopped.path_free_length == 0.0 and stopped.command.speed == 0.0


def test_a_point_already_within_the_clearance_stops_a_ugv_that_turns_towards_it():
    # Turning right about (0, -r_min), r_min = 0.6 / tan 30 deg = 1.039 m: the point, 0.845 m from the centre, keeps
    # that distance while it moves back along the body, so its distance from the centre line grows to
    # r_min - sqrt(0.845^2 - x^2) -> 0.195 m at x = 0, inside the body: deeper, a contact within the checked path.
    result = beside().step(ok(1.0, pose=BESIDE_POSE, heading=-math.radians(60)))
    assert result.path_free_length < 1.0
    assert result.command.speed < beside().step(ok(1.0, pose=BESIDE_POSE)).command.speed


def test_the_retrace_stops_before_the_body_leaves_seen_space():
    # The body stood on a straight trail along y = 0 from x = 0 to 2 m; the one kept scan looked forward (+x) from
    # base_link at (2, 0): every beam without a return, free space ahead of the laser only. Beside the trail, behind
    # the laser, nothing was seen: the far side of an obstacle whose seen face lies elsewhere may be there.
    controller = guarded()
    assert isinstance(controller, GuardedController)
    for x in np.arange(0.0, 2.0 + 1e-9, 0.05):
        controller.trail.add((float(x), 0.0, 0.0))
    controller.seen_scans.add(FREE, ANGLES, (2.0 + MANTA.laser_x, 0.0, 0.0))
    back = np.array([(1.9 - s, 0.0, 0.0) for s in np.arange(0.0, 0.3 + 1e-9, 0.015)])
    assert not controller._leaves_seen(back)  # straight back along the trail: inside the swept corridor
    # swinging 0.3 m to the side over the same 0.3 m: the body's side leaves the corridor (half width ~0.3 m) at once
    swing = np.array([(1.9 - s, -s, 0.0) for s in np.arange(0.0, 0.3 + 1e-9, 0.015)])
    assert controller._leaves_seen(swing)
    # ... unless the laser saw that side: a scan from behind the trail's start, the laser at x = -1 facing +x, free
    # up to turn_round.SEEN_RANGE (5 m) over ±90°, covers the swing's poses
    controller.seen_scans.add(FREE, ANGLES, (-1.0, 0.0, 0.0))
    assert not controller._leaves_seen(swing)
