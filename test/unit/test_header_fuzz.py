"""Scan headers fuzzed (hypothesis) through the conversion, VPH+ and every controller: a random header is either
refused (``InputError`` naming a field) or gives beams whose angles are the header's own, a heading along one of
them, and finite commands. Consistent headers of any geometry (any start, either sign of increment, up to 1200
beams) are generated as often as broken ones (zero, non-finite or wrong-sign increments, counts that disagree with
the angles, range limits the wrong way round).
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from sensor_msgs.msg import LaserScan

from vphmpc_ros.core.angles import wrap_angle
from vphmpc_ros.core.control import ControlInputs
from vphmpc_ros.core.controllers import build_controller
from vphmpc_ros.core.mpc import params_for_vehicle
from vphmpc_ros.core.status import VphState, VphStatusReport
from vphmpc_ros.core.vehicle import load_vehicle
from vphmpc_ros.core.vph import VphParams, compute_direction
from vphmpc_ros.ros.conversions import InputError, laser_scan_to_arrays, laser_scan_to_polar

VEHICLE = load_vehicle('manta')
FIELDS = ('ranges', 'angle_min', 'angle_max', 'angle_increment', 'range_min', 'range_max')

SPECIAL = st.sampled_from([0.0, math.nan, math.inf, -math.inf])


@st.composite
def headers(draw):
    """A LaserScan: half the time a consistent header of a random geometry (any start, either direction, 1 to 1200
    beams over at most one turn), else any mix of fields; ranges from a seeded mix of hits, misses, NaN and -inf.
    """
    if draw(st.booleans()):  # consistent: angle_max within one increment of the last beam, as drivers write it
        count = draw(st.integers(1, 1200))
        angle_min = draw(st.one_of(st.floats(-7.0, 7.0), st.floats(-math.pi, 0.0)))  # often a sector ahead
        increment = draw(st.floats(1e-4, 2.0 * math.pi / count)) * draw(st.sampled_from([1.0, -1.0]))
        angle_max = angle_min + (count - 1 + draw(st.floats(-0.9, 0.9))) * increment
        range_min = draw(st.floats(0.0, 1.0))
        range_max = draw(st.one_of(st.floats(range_min + 0.5, 40.0), st.just(math.inf)))
    else:
        count = draw(st.integers(0, 1200))
        angle_min = draw(st.one_of(st.floats(-7.0, 7.0), SPECIAL))
        increment = draw(st.one_of(st.floats(-0.05, 0.05), SPECIAL))
        angle_max = draw(st.one_of(st.floats(-7.0, 7.0), SPECIAL))
        range_min = draw(st.one_of(st.floats(-1.0, 2.0), SPECIAL))
        range_max = draw(st.one_of(st.floats(0.0, 40.0), SPECIAL))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    hits = draw(st.sampled_from([0.0, 0.02, 0.1, 0.3]))  # share of beams with a return
    ranges = np.where(rng.random(count) < hits, rng.uniform(0.0, 15.0, count), np.inf)
    ranges[rng.random(count) < 0.05] = np.nan
    ranges[rng.random(count) < 0.02] = -np.inf
    return LaserScan(
        angle_min=angle_min,
        angle_max=angle_max,
        angle_increment=increment,
        range_min=range_min,
        range_max=range_max,
        ranges=ranges.astype(np.float32).tolist(),
    )


@pytest.fixture(scope='module')
def controllers():
    params = params_for_vehicle(VEHICLE)
    return {name: build_controller(name, params, VEHICLE) for name in ('vphmpc', 'vph_only', 'ftg', 'dwa')}


def header_beam_angles(msg) -> np.ndarray:
    """The angles [rad] the header gives its beams, angle_min + i * angle_increment, as the message stores them."""
    return msg.angle_min + np.arange(len(msg.ranges)) * msg.angle_increment


def names_a_field(reason: str) -> bool:
    return reason.split(':')[0] in FIELDS


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    msg=headers(),
    goal_bearing=st.floats(-math.pi, math.pi),
    goal_distance=st.floats(0.5, 30.0),
    speed=st.floats(0.0, 2.0),
)
def test_a_random_header_is_refused_or_gives_a_heading_along_one_of_its_beams(
    controllers, msg, goal_bearing, goal_distance, speed
):
    try:
        scan = laser_scan_to_polar(msg)
    except InputError as exc:
        event(f'refused: {str(exc).split(":")[0]}')
        assert names_a_field(str(exc)), exc
        with pytest.raises(InputError):  # the scan baselines see the same verdict
            laser_scan_to_arrays(msg)
        return
    beams = header_beam_angles(msg)
    assert np.all(np.diff(scan.angles) > 0.0)  # increasing, whatever the sign of the increment
    np.testing.assert_array_equal(np.sort(scan.angles), np.sort(beams))  # the header's angles, no others
    # ... and they lie in the sector the header claims, angle_min to angle_max (within one increment)
    low, high = sorted((msg.angle_min, msg.angle_max))
    slack = abs(msg.angle_increment) * (1.0 + 1e-6)
    assert low - slack <= scan.angles[0] and scan.angles[-1] <= high + slack
    # each range stays with its beam: the reversal only reorders
    order = np.argsort(beams, kind='stable')
    np.testing.assert_array_equal(scan.ranges, np.asarray(msg.ranges, dtype=np.float64)[order])

    # P_r at the laser (origin_offset 0): a chosen direction is the angle of a beam of the header
    result = compute_direction(
        scan.ranges,
        scan.angles,
        goal_bearing,
        goal_distance,
        speed,
        VphParams(),
        range_min=scan.range_min,
        range_max=scan.range_max,
    )
    pose = (1.0, -2.0, 0.3)  # [m, m, rad] base_link in odom
    event(f'accepted: {result.status.value}')
    if result.status is VphState.OK:
        offsets = np.abs(wrap_angle_array(beams - result.direction))
        assert offsets.min() <= 1e-9, math.degrees(result.direction)
        heading = wrap_angle(pose[2] + result.direction)
    else:
        heading = None
    report = VphStatusReport(
        result.status if result.status is VphState.OK else VphState.BLOCKED,
        100.0,
        free_distance=result.free_distance,
        goal_distance=goal_distance,
        desired_heading=math.nan if heading is None else heading,
        goal_bearing=goal_bearing,
    )
    world_bearing = pose[2] + goal_bearing
    goal = (pose[0] + goal_distance * math.cos(world_bearing), pose[1] + goal_distance * math.sin(world_bearing))
    arrays = laser_scan_to_arrays(msg)
    for name, controller in controllers.items():
        inputs = ControlInputs(100.0, pose, speed, 0.0, report, heading, arrays, goal)
        command = controller.step(inputs).command
        values = (command.speed, command.steering_angle, command.steering_angle_velocity, command.acceleration)
        assert all(math.isfinite(v) for v in values), (name, command)


def wrap_angle_array(angles: np.ndarray) -> np.ndarray:
    """Angles [rad] wrapped to [-pi, pi)."""
    return np.mod(angles + math.pi, 2.0 * math.pi) - math.pi


def test_the_issue_s_zero_increment_is_refused_naming_the_field():
    # measured before the check: 181 free beams with angle_increment 0 gave status ok and a heading of -89.7 deg
    msg = LaserScan(angle_min=-math.pi / 2, angle_max=math.pi / 2, angle_increment=0.0, range_max=30.0)
    msg.ranges = [math.inf] * 181
    with pytest.raises(InputError, match='angle_increment: 0 with 181 beams'):
        laser_scan_to_polar(msg)
