"""map_server maps: image reading, occupancy semantics, merging cells into boxes, errors naming file and field."""

import math

import matplotlib.image
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from vphmpc_sim.geometry import Pose2D
from vphmpc_sim.maps import (
    MapError,
    OccupancyGrid,
    blocked_cells,
    grid_boxes,
    load_map,
    merge_cells,
    read_map_image,
    read_pgm,
)

FREE, UNKNOWN, OCCUPIED = 254, 205, 0


def write_pgm(path, pixels, comment=True):
    h, w = pixels.shape
    header = b'P5\n' + (b'# made by a test\n' if comment else b'') + b'%d %d\n255\n' % (w, h)
    path.write_bytes(header + pixels.astype(np.uint8).tobytes())


def write_map_yaml(path, image='map.pgm', **overrides):
    fields = {
        'image': image,
        'resolution': 0.5,
        'origin': '[1.0, -2.0, 0.0]',
        'negate': 0,
        'occupied_thresh': 0.65,
        'free_thresh': 0.196,
    }
    fields.update(overrides)
    path.write_text(''.join(f'{k}: {v}\n' for k, v in fields.items() if v is not None))
    return path


def test_pgm_binary_and_ascii_with_comments(tmp_path):
    pixels = np.array([[0, 128, 255], [10, 20, 30]])
    write_pgm(tmp_path / 'a.pgm', pixels)
    assert np.allclose(read_pgm(tmp_path / 'a.pgm'), pixels / 255.0)
    (tmp_path / 'b.pgm').write_text('P2\n# ascii\n3 2\n100\n0 50 100\n10 20 30\n')
    assert np.allclose(read_pgm(tmp_path / 'b.pgm'), np.array([[0, 50, 100], [10, 20, 30]]) / 100.0)


def test_png_is_read_as_grey(tmp_path):
    grey = np.array([[0.0, 1.0], [1.0, 0.0]])
    matplotlib.image.imsave(tmp_path / 'm.png', np.dstack([grey, grey, grey]))
    assert np.allclose(read_map_image(tmp_path / 'm.png'), grey, atol=1 / 255)


def test_trinary_semantics_unknown_blocks():
    grey = np.array([[FREE, UNKNOWN, OCCUPIED]]) / 255.0
    assert blocked_cells(grey, False, 0.65, 0.196).tolist() == [[False, True, True]]
    # negate: white is occupied
    assert blocked_cells(grey, True, 0.65, 0.196).tolist() == [[True, True, False]]


def test_unknown_cells_can_be_left_traversable():
    # a global planner that may plan through unknown space: only the occupied cell blocks
    grey = np.array([[FREE, UNKNOWN, OCCUPIED]]) / 255.0
    assert blocked_cells(grey, False, 0.65, 0.196, unknown_blocks=False).tolist() == [[False, False, True]]
    # negate: p = grey, so 254 -> 0.996 and 205 -> 0.804 are both occupied (> 0.65), 0 free
    assert blocked_cells(grey, True, 0.65, 0.196, unknown_blocks=False).tolist() == [[True, True, False]]
    between = np.array([[0.5]])  # p = 0.5 either way: unknown
    assert not blocked_cells(between, True, 0.65, 0.196, unknown_blocks=False).any()
    assert blocked_cells(between, True, 0.65, 0.196).all()
    # raw: the value is the occupancy in percent, 255 is unknown (-1): 10 % free, 50 % between, 90 % occupied
    raw = np.array([[10, 50, 90, 255]]) / 255.0
    assert blocked_cells(raw, False, 0.65, 0.196, 'raw').tolist() == [[False, True, True, True]]
    assert blocked_cells(raw, False, 0.65, 0.196, 'raw', unknown_blocks=False).tolist() == [[False, False, True, False]]


def test_map_rows_flipped_and_origin_applied(tmp_path):
    pixels = np.full((4, 6), FREE)
    pixels[0, 5] = OCCUPIED  # image top-right pixel = highest row of the map, last column
    write_pgm(tmp_path / 'map.pgm', pixels)
    grid = load_map(write_map_yaml(tmp_path / 'map.yaml'))
    assert grid.blocked.shape == (4, 6) and grid.blocked[3, 5] and grid.blocked.sum() == 1
    (box,) = grid_boxes(grid)
    # cell (ix 5, iy 3) of 0.5 m from the origin (1, -2): centre (1 + 5.5 * 0.5, -2 + 3.5 * 0.5) = (3.75, -0.25)
    assert (box.x, box.y, box.size_x, box.size_y) == pytest.approx((3.75, -0.25, 0.5, 0.5))


def test_origin_yaw_rotates_the_map():
    blocked = np.zeros((2, 2), dtype=bool)
    blocked[0, 1] = True  # cell centre (1.5, 0.5) in the map frame with resolution 1
    (box,) = grid_boxes(OccupancyGrid(blocked, 1.0, Pose2D(10.0, 0.0, math.pi / 2)))
    assert (box.x, box.y, box.yaw) == pytest.approx((9.5, 1.5, math.pi / 2))


def test_walls_merge_into_few_boxes():
    blocked = np.zeros((50, 80), dtype=bool)
    blocked[0, :] = blocked[-1, :] = True
    blocked[:, 0] = blocked[:, -1] = True
    blocked[10:40, 30:33] = True
    rects = merge_cells(blocked)
    assert len(rects) <= 5 < blocked.sum()


@settings(max_examples=60, deadline=None)
@given(arrays(bool, st.tuples(st.integers(1, 12), st.integers(1, 12))))
def test_merge_covers_exactly_the_blocked_cells_once(blocked):
    cover = np.zeros(blocked.shape, dtype=int)
    for ix, iy, nx, ny in merge_cells(blocked):
        assert nx >= 1 and ny >= 1
        cover[iy : iy + ny, ix : ix + nx] += 1
    assert np.array_equal(cover, blocked.astype(int))


@pytest.mark.parametrize(
    ('overrides', 'field'),
    [
        ({'resolution': None}, 'resolution'),
        ({'resolution': -1}, 'resolution'),
        ({'origin': '[0, 0]'}, 'origin'),
        ({'image': 'missing.pgm'}, 'image'),
        ({'mode': 'weird'}, 'mode'),
        ({'free_thresh': 0.9}, 'free_thresh'),
    ],
)
def test_bad_map_files_name_file_and_field(tmp_path, overrides, field):
    write_pgm(tmp_path / 'map.pgm', np.full((2, 2), FREE))
    path = write_map_yaml(tmp_path / 'map.yaml', **overrides)
    with pytest.raises(MapError, match=field) as err:
        load_map(path)
    assert str(path) in str(err.value)


def test_corrupt_image_is_reported(tmp_path):
    (tmp_path / 'map.pgm').write_bytes(b'P5\n10 10\n255\n\x00\x01')
    with pytest.raises(MapError, match="field 'image'"):
        load_map(write_map_yaml(tmp_path / 'map.yaml'))
