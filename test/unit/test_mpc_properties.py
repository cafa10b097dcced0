"""Property tests of the MPC core: whatever the state, reference and previous steering angle, the command is finite
and within the steering-angle limit, and (except vph_only) within the steering-rate limit of the angle applied now.
"""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from vphmpc_ros.core.control import CommandSource
from vphmpc_ros.core.mpc import MpcController, VphOnlyController, params_for_vehicle
from vphmpc_ros.core.vehicle import load_vehicle

MANTA = load_vehicle('manta')
F1TENTH = load_vehicle('f1tenth')
SETTINGS = settings(max_examples=300, deadline=None)

# One controller per configuration, reused across examples: its warm start and re-linearisation memory then come
# from unrelated earlier examples, which is the hard case.
CONTROLLERS = {
    (vehicle.name, relinearize): MpcController(params_for_vehicle(vehicle, relinearize=relinearize))
    for vehicle in (MANTA, F1TENTH)
    for relinearize in (False, True)
}
BASELINES = {vehicle.name: VphOnlyController(params_for_vehicle(vehicle)) for vehicle in (MANTA, F1TENTH)}

angles = st.floats(-20.0, 20.0, allow_nan=False)
positions = st.floats(-1e4, 1e4, allow_nan=False)
distances = st.one_of(st.floats(-1.0, 100.0, allow_nan=False), st.just(math.inf), st.just(math.nan))


def heading_error(desired, heading):
    """Desired minus current heading in [−π, π], written with atan2 (independent of the module's wrap)."""
    return math.atan2(math.sin(desired - heading), math.cos(desired - heading))


@SETTINGS
@given(
    vehicle=st.sampled_from(['manta', 'f1tenth']),
    relinearize=st.booleans(),
    x=positions,
    y=positions,
    heading=angles,
    desired=angles,
    applied=st.floats(-1.0, 1.0, allow_nan=False),
    free=distances,
    goal=distances,
    measured=st.floats(-1.0, 5.0, allow_nan=False),
)
def test_mpc_command_respects_both_limits(vehicle, relinearize, x, y, heading, desired, applied, free, goal, measured):
    controller = CONTROLLERS[(vehicle, relinearize)]
    p = controller.params
    result = controller.follow(np.array([x, y, heading]), desired, applied, free, goal, measured)
    command = result.command
    values = (command.steering_angle, command.steering_angle_velocity, command.speed, command.acceleration)
    assert all(math.isfinite(v) for v in values)
    assert abs(command.steering_angle) <= p.max_steering_angle
    applied_now = min(max(applied, -p.max_steering_angle), p.max_steering_angle)
    assert abs(command.steering_angle - applied_now) <= p.max_steering_step + 1e-12
    assert 0.0 <= command.speed <= p.reference_speed
    assert result.source in (CommandSource.MPC, CommandSource.FALLBACK)
    if result.predicted is not None:
        assert np.all(np.isfinite(result.predicted))


@SETTINGS
@given(
    vehicle=st.sampled_from(['manta', 'f1tenth']),
    heading=angles,
    desired=angles,
    applied=st.floats(-1.0, 1.0, allow_nan=False),
    free=distances,
)
def test_vph_only_saturates_and_ignores_the_rate_limit(vehicle, heading, desired, applied, free):
    controller = BASELINES[vehicle]
    p = controller.params
    command = controller.follow(np.array([0.0, 0.0, heading]), desired, applied, free).command
    expected = min(max(heading_error(desired, heading), -p.max_steering_angle), p.max_steering_angle)
    assert command.steering_angle == pytest.approx(expected, abs=1e-9)
    assert abs(command.steering_angle) <= p.max_steering_angle
    assert command.steering_angle_velocity == 0.0  # ackermann_msgs: as fast as possible
    assert math.isfinite(command.speed) and command.speed >= 0.0


def test_vph_only_jumps_by_more_than_the_rate_limit_allows():
    p = BASELINES['manta'].params
    command = BASELINES['manta'].follow(np.zeros(3), math.pi / 2, -p.max_steering_angle, math.inf).command
    assert command.steering_angle == pytest.approx(p.max_steering_angle)
    assert command.steering_angle - (-p.max_steering_angle) == pytest.approx(2 * p.max_steering_angle)
    assert 2 * p.max_steering_angle > 17 * p.max_steering_step  # 60° in one step, the limit allows 3.5°


@settings(max_examples=40, deadline=None)
@given(
    heading=st.floats(-math.pi, math.pi),
    desired=st.floats(-math.pi, math.pi),
    applied=st.floats(-0.5, 0.5),
    alpha=st.floats(-math.pi, math.pi),
    shift=st.tuples(st.floats(-100, 100), st.floats(-100, 100)),
)
def test_steering_does_not_depend_on_the_world_frame(heading, desired, applied, alpha, shift):
    assume(abs(abs(heading_error(desired, heading)) - math.pi) > 1e-6)  # at ±π either turn is right
    params = params_for_vehicle(MANTA)
    reference = MpcController(params).follow(np.array([0.0, 0.0, heading]), desired, applied, 10.0).command
    moved = MpcController(params).follow(np.array([*shift, heading + alpha]), desired + alpha, applied, 10.0).command
    assert moved.steering_angle == pytest.approx(reference.steering_angle, abs=1e-5)
    assert moved.speed == pytest.approx(reference.speed, abs=1e-12)  # cos of the wrapped heading error
