"""ROS ``map_server`` maps (YAML + PGM/PNG image) -> occupancy grid -> a few large static boxes.

The YAML keys are those of ``map_server``/``nav2_map_server``: ``image``, ``resolution`` [m/cell], ``origin``
``[x, y, yaw]`` (pose of the lower-left pixel [m, m, rad]), ``negate``, ``occupied_thresh``, ``free_thresh`` and
optional ``mode`` (``trinary`` default, ``scale``, ``raw``). Occupied *and* unknown cells become walls: the vehicle
may not drive where the map does not say it is free.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from vphmpc_sim.geometry import Box, Pose2D


class MapError(ValueError):
    """A map file is missing, unreadable or has a missing or invalid field; the message names file and field."""


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """A blocked/free grid. ``blocked[iy, ix]`` is cell column ``ix``, row ``iy`` counted from the *bottom*
    (the image flipped so that +y is up); the cell spans ``[ix, ix+1) * resolution`` along the map's x axis.
    """

    blocked: np.ndarray  # (H, W) bool: occupied or unknown
    resolution: float  # [m/cell]
    origin: Pose2D  # pose of the lower-left corner of cell (0, 0) in the world [m, m, rad]
    source: str = '<grid>'


def read_pgm(path: Path) -> np.ndarray:
    """A binary (P5) or ASCII (P2) PGM image -> array (H, W) of grey values scaled to [0, 1], row 0 at the top."""
    data = path.read_bytes()
    tokens: list[bytes] = []
    pos = 0
    while len(tokens) < 4:  # magic, width, height, maxval; comments start with '#'
        while pos < len(data) and data[pos : pos + 1].isspace():
            pos += 1
        if data[pos : pos + 1] == b'#':
            pos = data.index(b'\n', pos) + 1
            continue
        start = pos
        while pos < len(data) and not data[pos : pos + 1].isspace():
            pos += 1
        if start == pos:
            raise ValueError('truncated PGM header')
        tokens.append(data[start:pos])
    magic, width, height, maxval = tokens[0], int(tokens[1]), int(tokens[2]), int(tokens[3])
    if magic not in (b'P5', b'P2') or width <= 0 or height <= 0 or not 0 < maxval < 65536:
        raise ValueError(f'not a PGM image (magic {magic!r}, size {width}x{height}, maxval {maxval})')
    if magic == b'P5':
        dtype = np.dtype('>u2') if maxval > 255 else np.dtype('u1')
        raw = np.frombuffer(data, dtype=dtype, count=width * height, offset=pos + 1)
    else:
        raw = np.array(data[pos:].split()[: width * height], dtype=np.int64)
    if raw.size != width * height:
        raise ValueError(f'PGM image has {raw.size} pixels, header says {width}x{height}')
    return raw.reshape(height, width).astype(float) / maxval


def read_map_image(path: Path) -> np.ndarray:
    """A PGM or PNG (or any matplotlib-readable) image -> grey values (H, W) in [0, 1], row 0 at the top.

    Colour images are averaged over their colour channels (alpha ignored), as map_server does.
    """
    if path.suffix.lower() == '.pgm':
        return read_pgm(path)
    import matplotlib.image  # here: only PNG maps need it, and matplotlib is slow to import (python -X importtime)

    img = np.asarray(matplotlib.image.imread(str(path)), dtype=float)
    if img.dtype.kind in 'ui' or img.max() > 1.0:
        img = img / 255.0
    if img.ndim == 3:
        img = img[..., :3].mean(axis=-1) if img.shape[-1] >= 3 else img[..., 0]
    return img


def blocked_cells(
    grey: np.ndarray,
    negate: bool,
    occupied_thresh: float,
    free_thresh: float,
    mode: str = 'trinary',
    unknown_blocks: bool = True,
) -> np.ndarray:
    """Grey image (H, W) in [0, 1] -> blocked mask (H, W), True for occupied or unknown (map_server semantics).

    ``trinary``/``scale``: occupancy p = (1 - grey) (or grey when ``negate``); free iff p < free_thresh, occupied
    iff p > occupied_thresh, unknown between. ``raw``: the pixel value (0..255) is the occupancy in percent; free
    iff value < free_thresh * 100, occupied iff occupied_thresh * 100 < value <= 100, unknown otherwise (255 is
    map_server's -1). With ``unknown_blocks`` False only the occupied cells block: what a global planner that may
    plan through unknown space sees (ROS navigation's ``allow_unknown``).
    """
    if mode == 'raw':
        value = np.rint(grey * 255.0)
        if unknown_blocks:
            return value >= free_thresh * 100.0
        return (value > occupied_thresh * 100.0) & (value <= 100.0)
    p = grey if negate else 1.0 - grey
    if unknown_blocks:
        # occupied (p > occupied_thresh) and unknown (between the thresholds) both block
        return ~(p < free_thresh)
    return p > occupied_thresh


def merge_cells(blocked: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Cover the True cells of ``blocked`` (H, W) exactly with disjoint rectangles (ix, iy, nx, ny) [cells].

    Greedy: take the first uncovered cell in row-major order, grow it right as far as possible, then grow the
    whole span up (increasing iy) while every cell of the next row is blocked and uncovered. Walls one cell thick
    become one rectangle each; open areas of unknown become a few large ones.
    """
    todo = np.array(blocked, dtype=bool, copy=True)
    h, w = todo.shape
    rects = []
    for iy in range(h):
        row = todo[iy]
        while row.any():
            ix = int(np.argmax(row))
            run = row[ix:]
            nx = int(np.argmin(run)) if not run.all() else len(run)
            ny = 1
            while iy + ny < h and todo[iy + ny, ix : ix + nx].all():
                ny += 1
            todo[iy : iy + ny, ix : ix + nx] = False
            rects.append((ix, iy, nx, ny))
    return rects


def grid_boxes(grid: OccupancyGrid) -> tuple[Box, ...]:
    """The blocked cells of ``grid`` as a few large world-frame boxes (see :func:`merge_cells`)."""
    res, o = grid.resolution, grid.origin
    c, s = math.cos(o.yaw), math.sin(o.yaw)
    boxes = []
    for ix, iy, nx, ny in merge_cells(grid.blocked):
        mx, my = (ix + 0.5 * nx) * res, (iy + 0.5 * ny) * res  # centre in the map frame
        boxes.append(Box(o.x + c * mx - s * my, o.y + s * mx + c * my, o.yaw, nx * res, ny * res))
    return tuple(boxes)


_MAP_MODES = ('trinary', 'scale', 'raw')


def _number(data: dict, key: str, source: str, default=None) -> float:
    if key not in data:
        if default is None:
            raise MapError(f'{source}: missing field {key!r}')
        return default
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise MapError(f'{source}: field {key!r} must be a finite number, got {value!r}')
    return float(value)


def load_map(path: str | Path, unknown_blocks: bool = True) -> OccupancyGrid:
    """Load a map_server YAML file (image path relative to the YAML file) into an :class:`OccupancyGrid`; its
    unknown cells block unless ``unknown_blocks`` is False (:func:`blocked_cells`).
    """
    path = Path(path)
    source = str(path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise MapError(f'{source}: cannot read map file: {exc}') from exc
    if not isinstance(data, dict):
        raise MapError(f'{source}: expected a mapping of map_server fields')
    image = data.get('image')
    if not isinstance(image, str) or not image:
        raise MapError(f"{source}: field 'image' must be a file name")
    resolution = _number(data, 'resolution', source)
    if resolution <= 0.0:
        raise MapError(f"{source}: field 'resolution' must be > 0, got {resolution}")
    origin = data.get('origin')
    if (
        not isinstance(origin, list)
        or len(origin) != 3
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in origin)
    ):
        raise MapError(f"{source}: field 'origin' must be [x, y, yaw], got {origin!r}")
    negate = data.get('negate', 0)
    if negate not in (0, 1, True, False):
        raise MapError(f"{source}: field 'negate' must be 0 or 1, got {negate!r}")
    occupied = _number(data, 'occupied_thresh', source, 0.65)
    free = _number(data, 'free_thresh', source, 0.25)
    if not 0.0 <= free <= occupied <= 1.0:
        raise MapError(
            f"{source}: fields 'free_thresh' <= 'occupied_thresh' must lie in [0, 1], got {free} and {occupied}"
        )
    mode = data.get('mode', 'trinary')
    if mode not in _MAP_MODES:
        raise MapError(f"{source}: field 'mode' must be one of {_MAP_MODES}, got {mode!r}")
    image_path = (path.parent / image).resolve()
    try:
        grey = read_map_image(image_path)
    except (OSError, ValueError, SyntaxError) as exc:
        raise MapError(f"{source}: field 'image': cannot read {image_path}: {exc}") from exc
    blocked = blocked_cells(grey, bool(negate), occupied, free, mode, unknown_blocks)[::-1]  # image row 0 is the top
    return OccupancyGrid(
        blocked=np.ascontiguousarray(blocked),
        resolution=resolution,
        origin=Pose2D(*(float(v) for v in origin)),
        source=source,
    )
