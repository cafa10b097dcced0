"""Angles: the one :func:`wrap_angle` of the project (VPH+, the MPC, the guards, the baselines, the nodes)."""

from __future__ import annotations

import math

import numpy as np

TWO_PI = 2.0 * math.pi  # [rad] the float 2π, exactly twice the float π


def wrap_angle(angle):
    """The direction of ``angle`` [rad] as an angle in (−π, π] [rad]: a float for a scalar (a 0-d array included),
    a float array of the same shape for an array. Not finite (NaN, ±inf) -> NaN.

    Exact: the result is ``angle − k·2π`` for the float 2π and an integer k, with no rounding (``fmod`` is exact, and
    the one shift by 2π after it is exact by Sterbenz's lemma, as |fmod| lies in [π, 2π) when it is applied). An
    angle already in (−π, π] comes back unchanged, so wrapping twice changes nothing, and a tiny angle stays itself
    (computing with ``angle + π`` would round it to 0).
    """
    if np.ndim(angle) == 0:
        value = float(angle)
        if not math.isfinite(value):
            return math.nan
        wrapped = math.fmod(value, TWO_PI)  # in (−2π, 2π), the sign of ``value``
        if wrapped > math.pi:
            return wrapped - TWO_PI
        if wrapped <= -math.pi:
            return wrapped + TWO_PI
        return wrapped
    with np.errstate(invalid='ignore'):  # fmod of ±inf is NaN, the documented answer
        wrapped = np.fmod(np.asarray(angle, dtype=float), TWO_PI)
    wrapped = np.where(wrapped > math.pi, wrapped - TWO_PI, wrapped)
    return np.where(wrapped <= -math.pi, wrapped + TWO_PI, wrapped)
