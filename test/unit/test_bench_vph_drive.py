"""``tools/bench_vph.py``'s drive for the node benchmark: a lane through a forest, by geometry. Every tree's edge lies
at least LANE from the lane's centre line, so a beam at angle a from the laser on that line meets one no nearer than
LANE / |sin a| >= LANE (less the range noise), and the beam straight ahead meets none."""

import numpy as np
from project_tools import load_tool


def test_the_drive_keeps_its_lane_clear_and_moves_at_the_drive_speed():
    tool = load_tool('bench_vph')
    rate, count = 20.0, 60
    xs, scans, length = tool.drive_scans(181, count, rate, 0.3, np.random.default_rng(3))
    assert np.allclose(np.diff(xs), tool.DRIVE_SPEED / rate)  # 5 cm per scan at 1 m/s and 20 Hz
    assert length == tool.DRIVE_SPEED * count / rate
    angles = tool.beam_angles(181)
    ahead = int(np.argmin(np.abs(angles)))
    hits = 0
    for ranges in scans:
        assert ranges.shape == (181,)
        finite = np.isfinite(ranges)
        assert not finite[ahead]  # nothing in the lane: a miss (or a NaN beam)
        floor = tool.LANE / np.maximum(np.abs(np.sin(angles[finite])), 1e-9) - 5 * tool.NOISE
        assert np.all(ranges[finite] >= floor)
        hits += int(finite.sum())
    assert hits > count * 20  # the forest is seen: on average more than 20 beams of each scan end on a tree
