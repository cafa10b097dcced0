"""The body's exact footprint (vphmpc_ros.core.footprint) against hand geometry.

The manta's footprint with a 0.05 m clearance: body x in [-0.15, 0.75], |y| <= 0.225 in base_link, so the
rectangle x in [-0.20, 0.80], |y| <= 0.275 (centre x = 0.30, half-length 0.50).
"""

import math

import numpy as np
import pytest

from vphmpc_ros.core.footprint import (
    Footprint,
    arc_poses,
    body_footprint,
    densify,
    first_contact,
    free_length,
    points_inside,
    signed_distance,
    sweep_is_free,
    swept_free_length,
    vehicle_footprint,
)
from vphmpc_ros.core.vehicle import load_vehicle

MANTA = body_footprint(0.9, 0.45, 0.15, clearance=0.05)
EPS = 1e-3  # [m] "just" inside / outside


def to_world(pose, body_points):
    """Body-frame points (x forward, y left) -> world, by the rotation of the pose (geometry, not the module)."""
    x, y, theta = pose
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[x + c * bx - s * by, y + s * bx + c * by] for bx, by in body_points])


def test_footprint_of_the_body_and_the_vehicle_file():
    assert (MANTA.rear, MANTA.front, MANTA.half_width) == pytest.approx((-0.20, 0.80, 0.275))
    assert MANTA.centre_x == pytest.approx(0.30)
    assert MANTA.half_length == pytest.approx(0.50)
    assert MANTA.reach == pytest.approx(math.hypot(0.80, 0.275))  # the front corners are the farthest
    assert vehicle_footprint(load_vehicle('manta'), 0.05) == MANTA
    with pytest.raises(ValueError):
        body_footprint(0.9, 0.45, 0.15, clearance=-0.01)
    with pytest.raises(ValueError):
        body_footprint(0.0, 0.45, 0.15, clearance=0.0)
    with pytest.raises(ValueError):
        Footprint(0.5, 0.5, 0.2)


# (point just inside, point just outside, the outside one's distance to the rectangle) in base_link, for the
# middle of each side and each corner
DIAGONAL = math.hypot(EPS, EPS)
SIDES_AND_CORNERS = [
    ((0.80 - EPS, 0.0), (0.80 + EPS, 0.0), EPS),  # front
    ((-0.20 + EPS, 0.0), (-0.20 - EPS, 0.0), EPS),  # rear
    ((0.30, 0.275 - EPS), (0.30, 0.275 + EPS), EPS),  # left
    ((0.30, -0.275 + EPS), (0.30, -0.275 - EPS), EPS),  # right
    ((0.80 - EPS, 0.275 - EPS), (0.80 + EPS, 0.275 - EPS), EPS),  # front-left corner, out through the front
    ((0.80 - EPS, 0.275 - EPS), (0.80 - EPS, 0.275 + EPS), EPS),  # front-left corner, out through the side
    ((0.80 - EPS, -0.275 + EPS), (0.80 + EPS, -0.275 - EPS), DIAGONAL),  # front-right corner, out diagonally
    ((-0.20 + EPS, 0.275 - EPS), (-0.20 - EPS, 0.275 + EPS), DIAGONAL),  # rear-left corner
    ((-0.20 + EPS, -0.275 + EPS), (-0.20 + EPS, -0.275 - EPS), EPS),  # rear-right corner, out through the side
]


@pytest.mark.parametrize('pose', [(0.0, 0.0, 0.0), (3.0, -2.0, math.radians(30.0)), (1.0, 2.0, math.pi / 2)])
@pytest.mark.parametrize(('inside', 'outside', 'outside_distance'), SIDES_AND_CORNERS)
def test_points_just_inside_and_outside_each_side_and_corner(pose, inside, outside, outside_distance):
    points = to_world(pose, [inside, outside])
    np.testing.assert_array_equal(points_inside(MANTA, pose, points), [True, False])
    # the inside point is EPS from its nearest side (both sides at a corner)
    np.testing.assert_allclose(signed_distance(MANTA, pose, points), [-EPS, outside_distance], atol=1e-9)
    assert first_contact(MANTA, np.array([pose]), points[1:]) is None  # the path check agrees
    assert first_contact(MANTA, np.array([pose]), points[:1]) == 0


def test_rotated_by_90_degrees_in_world_coordinates():
    # at (1, 2) facing +y, the body's x axis is world +y and its left (+y) is world -x: the front-left corner
    # (0.80, 0.275) is at (1 - 0.275, 2 + 0.80) = (0.725, 2.80)
    pose = (1.0, 2.0, math.pi / 2)
    points = np.array([[0.725 + EPS, 2.80 - EPS], [0.725 - EPS, 2.80], [1.0, 1.80 + EPS], [1.0, 1.80 - EPS]])
    np.testing.assert_array_equal(points_inside(MANTA, pose, points), [True, False, True, False])


def test_signed_distance_inside_outside_and_on_the_boundary():
    pose = (0.0, 0.0, 0.0)
    points = np.array([[1.0, 0.0], [0.30, 0.0], [0.83, 0.315], [0.80, 0.10], [0.75, 0.0], [math.nan, 0.0]])
    # 0.2 ahead of the front; the centre is 0.275 from the long sides (nearer than the ends at 0.5); 0.03 and
    # 0.04 beyond the front-left corner: 0.05; on the front side; 0.05 behind the front side; NaN
    np.testing.assert_allclose(
        signed_distance(MANTA, pose, points), [0.2, -0.275, 0.05, 0.0, -0.05, math.nan], atol=1e-12
    )
    assert not points_inside(MANTA, pose, np.array([[math.nan, 0.0]]))[0]


STRAIGHT = np.column_stack((np.arange(0.0, 2.01, 0.1), np.zeros(21), np.zeros(21)))  # x = 0, 0.1, ..., 2.0


def test_first_contact_and_free_length_along_a_straight_path():
    # a post at (2.05, 0): the front edge x + 0.80 reaches it from x = 1.25: first pose 1.3 (index 13), free 1.2
    assert first_contact(MANTA, STRAIGHT, np.array([[2.05, 0.0]])) == 13
    assert free_length(MANTA, STRAIGHT, np.array([[2.05, 0.0]])) == pytest.approx(1.2)
    # beside the path at 0.27 (inside the half-width 0.275): the body covers x - 0.20 ... x + 0.80, so a point at
    # x = 1.05 is reached from x = 0.25: index 3, free 0.2
    assert first_contact(MANTA, STRAIGHT, np.array([[1.05, 0.27]])) == 3
    assert free_length(MANTA, STRAIGHT, np.array([[1.05, 0.27]])) == pytest.approx(0.2)
    assert first_contact(MANTA, STRAIGHT, np.array([[0.3, 0.1]])) == 0  # inside now
    assert free_length(MANTA, STRAIGHT, np.array([[0.3, 0.1]])) == 0.0
    assert free_length(MANTA, STRAIGHT, np.empty((0, 2))) == math.inf
    assert free_length(MANTA, STRAIGHT, np.array([[math.inf, 0.0], [math.nan, 1.0]])) == math.inf


def test_a_0_6_m_gap_is_free_for_the_0_55_m_footprint():
    # two rows of posts at y = +-0.30 (a 0.60 m gap) along the whole path: 0.30 > 0.275, never touched. The path
    # check's three discs (radius sqrt(0.15² + 0.225²) + 0.05 = 0.320 m, centres on the x axis) would touch them.
    xs = np.arange(-0.5, 3.0, 0.05)
    posts = np.vstack((np.column_stack((xs, np.full_like(xs, 0.30))), np.column_stack((xs, np.full_like(xs, -0.30)))))
    assert first_contact(MANTA, STRAIGHT, posts) is None
    narrower = posts * [1.0, 0.27 / 0.30]  # the same rows at +-0.27: touched at once
    assert first_contact(MANTA, STRAIGHT, narrower) == 0


def test_first_contact_along_a_path_heading_north():
    north = STRAIGHT[:, [1, 0, 2]] + [0.0, 0.0, math.pi / 2]  # (0, y) facing +y
    assert first_contact(MANTA, north, np.array([[0.0, 2.05]])) == 13
    # the body's left is world -x: a point at (-0.27, 1.05) is like (1.05, 0.27) above
    assert first_contact(MANTA, north, np.array([[-0.27, 1.05]])) == 3
    assert first_contact(MANTA, north, np.array([[0.28, 1.05]])) is None


def test_receding_lets_the_body_back_away_from_a_point_it_touches():
    touched = np.array([[0.78, 0.0]])  # 0.02 inside the front edge
    back = STRAIGHT[:6] * [-1.0, 0.0, 0.0]  # reversing 0.5 m: the point leaves the body
    forward = STRAIGHT[:6]
    assert first_contact(MANTA, back, touched) == 0
    assert first_contact(MANTA, back, touched, receding=True) is None
    assert first_contact(MANTA, forward, touched, receding=True) == 1  # deeper at once
    # another point met on the way back still counts: the rear edge x - 0.20 reaches -0.65 from x = -0.45
    assert first_contact(MANTA, back, np.vstack((touched, [[-0.65, 0.1]])), receding=True) == 5


def test_densify_bounds_every_body_point_step():
    dense = densify(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), max_step=0.3, reach=0.0)
    np.testing.assert_allclose(dense[:, 0], [0.0, 0.25, 0.5, 0.75, 1.0])  # ceil(1 / 0.3) = 4 steps
    turn = densify(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), max_step=0.1, reach=0.5)
    np.testing.assert_allclose(turn[:, 2], [0.0, 0.2, 0.4, 0.6, 0.8, 1.0])  # 0.5 m * 1 rad / 0.1 m = 5 steps
    # across ±π the short way: 3.1 -> -3.1 rad is a turn of 2π - 6.2 = 0.083 rad, one step at reach 0.5, 0.1 m
    across = densify(np.array([[0.0, 0.0, 3.1], [0.0, 0.0, -3.1]]), max_step=0.1, reach=0.5)
    np.testing.assert_allclose(across[:, 2], [3.1, 2 * math.pi - 3.1])


def test_arc_poses_are_the_exact_circle():
    # curvature 1/m, a quarter turn forward to the left: (sin θ, 1 - cos θ) ends at (1, 1) facing +y
    np.testing.assert_allclose(arc_poses((0.0, 0.0, 0.0), 1.0, math.pi / 2, 5)[-1], [1.0, 1.0, math.pi / 2], atol=1e-12)
    # reversing with the same steering: back and to the left, turning clockwise, ends at (-1, 1) facing -y
    np.testing.assert_allclose(
        arc_poses((0.0, 0.0, 0.0), 1.0, -math.pi / 2, 5)[-1], [-1.0, 1.0, -math.pi / 2], atol=1e-12
    )
    np.testing.assert_allclose(arc_poses((1.0, 2.0, math.pi), 0.0, 0.5, 3)[:, 0], [1.0, 0.75, 0.5])


def test_the_sweep_finds_a_post_between_two_far_apart_poses():
    jump = np.array([[0.0, 0.0, 0.0], [-2.0, 0.0, 0.0]])  # 2 m straight back in one step
    post = np.array([[-1.0, 0.0]])
    # the rectangles at the two poses (x in [-0.2, 0.8] and [-2.2, -1.2]) miss it; the rear edge x - 0.20 passes
    # it at x = -0.80. With a 0.01 m tolerance the grown rear edge touches from x = -0.79, and samples are
    # at most 0.02 m apart: free length in [0.80 - 0.03, 0.80]
    assert first_contact(MANTA, jump, post) is None
    free = swept_free_length(MANTA, jump, post, tolerance=0.01)
    assert 0.77 - 1e-9 <= free <= 0.80
    assert not sweep_is_free(MANTA, jump, post)
    assert sweep_is_free(MANTA, jump, np.array([[-1.0, 0.30]]))  # beside the corridor: 0.30 > 0.275 + 0.01·√2


def test_the_sweep_of_a_rotation_reaches_the_corner_circle_only():
    # a rotation in place by 90° (x, y fixed: the linear interpolation is the exact rotation about base_link).
    # The front corners are farthest, at ρ = √(0.80² + 0.275²) = 0.846 m. A point at 0.84 m and 60°: in the body
    # frame after a rotation α it is at 0.84·(cos(60° − α), sin(60° − α)), inside when |sin(60° − α)| ≤ 0.275/0.84
    # and 0.84·cos(60° − α) ≤ 0.80, i.e. |60° − α| ≤ 17.8°: at some α in [0°, 90°] but not at 0° or 90°
    spin = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, math.pi / 2]])
    inside = np.array([[0.84 * math.cos(math.radians(60.0)), 0.84 * math.sin(math.radians(60.0))]])
    assert first_contact(MANTA, spin, inside) is None
    assert not sweep_is_free(MANTA, spin, inside)
    # at 0.87 m: beyond every footprint point (0.846) and its 0.01 m growth (corner at √(0.81² + 0.285²) = 0.859)
    outside = inside * (0.87 / 0.84)
    assert sweep_is_free(MANTA, spin, outside)


def test_the_sweep_misses_no_point_near_the_corner_circle():
    # 1 mm inside the front corners' circle (ρ = 0.846 m), a point is inside the body only while a corner passes
    # within a few millimetres of it; the samples of the rotation are up to 2 cm apart at the corners, so only
    # the tolerance's growth of the footprint catches every such point: from 1° to 89° past the front-left corner
    rho = MANTA.reach
    corner = math.atan2(0.275, 0.80)
    spin = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, math.pi / 2]])
    for past in np.radians(np.arange(1.0, 90.0)):
        point = np.array([[(rho - 1e-3) * math.cos(corner + past), (rho - 1e-3) * math.sin(corner + past)]])
        assert not sweep_is_free(MANTA, spin, point), math.degrees(past)


def test_the_reverse_at_full_lock_sweeps_the_outer_corner_annulus():
    # reversing 0.5 m with the steering at the left lock, r = 0.6 / tan 30° = 1.0392 m: the body turns clockwise
    # about C = (0, r) by 0.5 / r = 27.6°. The front-right corner (0.80, -0.275) is at 1.5386 m from C, at
    # -58.67°, and goes to -86.2°. A post at 1.52 m from C at -72° is inside the body near the middle of the
    # reverse (rotated back by 13.4° it is at (0.792, -0.258) in base_link) but not at its start ((0.470, -0.406))
    r = 0.6 / math.tan(math.radians(30.0))
    reverse = arc_poses((0.0, 0.0, 0.0), 1.0 / r, -0.5, 11)
    angle = math.radians(-72.0)
    post = np.array([[1.52 * math.cos(angle), r + 1.52 * math.sin(angle)]])
    assert not points_inside(MANTA, reverse[0], post)[0]
    assert not points_inside(MANTA, reverse[-1], post)[0]
    assert not sweep_is_free(MANTA, reverse, post)
    # at 1.56 m from C: beyond the corner's circle (1.5386) and its growth (√(0.81² + 1.3242²) = 1.5523 m)
    assert sweep_is_free(MANTA, reverse, np.array([[1.56 * math.cos(angle), r + 1.56 * math.sin(angle)]]))
    # straight back 0.5 m: a post 0.75 m behind base_link stays 0.05 m clear of the rear edge (-0.20 - 0.5), one
    # 0.65 m behind is reached after 0.45 m (reported short by at most 3 x the 0.01 m tolerance)
    straight = arc_poses((0.0, 0.0, 0.0), 0.0, -0.5, 6)
    assert sweep_is_free(MANTA, straight, np.array([[-0.75, 0.0]]))
    assert 0.42 - 1e-9 <= swept_free_length(MANTA, straight, np.array([[-0.65, 0.0]])) <= 0.45


def test_bad_input_is_refused():
    with pytest.raises(ValueError):
        first_contact(MANTA, np.zeros((3, 2)), np.zeros((1, 2)))
    with pytest.raises(ValueError):
        first_contact(MANTA, STRAIGHT, np.zeros((3, 3)))
    with pytest.raises(ValueError):
        swept_free_length(MANTA, STRAIGHT, np.zeros((1, 2)), tolerance=0.0)
    with pytest.raises(ValueError):  # an unknown pose is never a free path
        first_contact(MANTA, np.array([[0.0, math.nan, 0.0]]), np.zeros((1, 2)))
    with pytest.raises(ValueError):
        points_inside(MANTA, (0.0, 0.0, math.inf), np.zeros((1, 2)))
    assert first_contact(MANTA, np.empty((0, 3)), np.zeros((1, 2))) is None
