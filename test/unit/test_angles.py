"""wrap_angle (vphmpc_ros/core/angles.py): (−π, π], exact, scalars and arrays, non-finite input."""

import math
from fractions import Fraction

import numpy as np
import pytest

from vphmpc_ros.core.angles import TWO_PI, wrap_angle


@pytest.mark.parametrize(
    'angle, wrapped',
    [
        (0.0, 0.0),
        (math.pi, math.pi),  # the upper end is inside
        (-math.pi, math.pi),  # the lower end is not: it is the same direction as π
        (3 * math.pi, math.pi),
        (-3 * math.pi, math.pi),
        (TWO_PI, 0.0),
        (-0.5 - TWO_PI, -0.5),
        (0.5 + 2 * TWO_PI, 0.5),
        (math.radians(190.0), math.radians(-170.0)),
        (math.radians(-190.0), math.radians(170.0)),
    ],
)
def test_wraps_into_minus_pi_exclusive_pi_inclusive(angle, wrapped):
    assert wrap_angle(angle) == pytest.approx(wrapped, abs=1e-12)
    assert wrap_angle(np.array([angle]))[0] == pytest.approx(wrapped, abs=1e-12)


def test_an_angle_in_range_comes_back_unchanged_and_wrapping_twice_changes_nothing():
    rng = np.random.default_rng(1)
    inside = np.concatenate([rng.uniform(-math.pi, math.pi, 10_000), [1e-300, -1e-300, 5e-324, math.pi]])
    inside = inside[inside > -math.pi]
    assert np.array_equal(wrap_angle(inside), inside)  # bit for bit
    assert all(wrap_angle(float(a)) == a for a in inside[:1000])
    outside = rng.uniform(-1e3, 1e3, 10_000)
    once = wrap_angle(outside)
    assert np.all((once > -math.pi) & (once <= math.pi))
    assert np.array_equal(wrap_angle(once), once)


def test_the_result_is_the_angle_minus_whole_turns_exactly():
    # in exact rational arithmetic: angle - wrap_angle(angle) = k * (the float 2π) for an integer k
    rng = np.random.default_rng(2)
    for angle in rng.uniform(-1e3, 1e3, 200):
        turns = (Fraction(float(angle)) - Fraction(wrap_angle(float(angle)))) / Fraction(TWO_PI)
        assert turns.denominator == 1


def test_scalars_give_floats_and_arrays_give_arrays_of_their_shape():
    assert type(wrap_angle(7.0)) is float and type(wrap_angle(np.float64(7.0))) is float
    assert type(wrap_angle(np.array(7.0))) is float and type(wrap_angle(3)) is float
    grid = wrap_angle(np.full((2, 3), 7.0))
    assert grid.shape == (2, 3) and grid.dtype == np.float64
    assert wrap_angle([7.0, -7.0]) == pytest.approx([7.0 - TWO_PI, TWO_PI - 7.0])


def test_non_finite_angles_give_nan_without_a_warning():
    with np.errstate(all='raise'):
        assert (
            math.isnan(wrap_angle(math.inf)) and math.isnan(wrap_angle(-math.inf)) and math.isnan(wrap_angle(math.nan))
        )
        assert np.all(np.isnan(wrap_angle(np.array([math.inf, -math.inf, math.nan]))))
