"""BARN (Benchmark for Autonomous Robot Navigation) worlds -> benchmark scenarios, and the BARN challenge score.

Data: ``<benchmarks>/barn/barn_<i>.json`` (format in ``<benchmarks>/README.md``): ``cylinders`` ``[[x, y, radius],
...]`` [m], ``start`` {x, y, yaw}, ``goal`` {x, y, tolerance}, ``time_limit`` [s], ``optimal_path_length`` L [m].
Every cylinder becomes a ``cylinder`` obstacle, the vehicle is the F1TENTH car (issue 7), and the data set's L is the
scenario's reference path length (the challenge's score is defined on it).

Score of one run (the BARN challenge): ``score = success * OT / clip(AT, 2*OT, 8*OT)``, ``OT = L / 2.0`` (2 m/s),
AT the run's time [s]; a successful run scores between 0.125 and 0.5.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import TypedDict

from vphmpc_ros.bench import BenchmarkDataError, benchmarks_dir
from vphmpc_ros.bench.scenarios import make_scenario

BARN_VEHICLE = 'f1tenth'
BARN_OPTIMAL_SPEED = 2.0  # [m/s] OT = L / BARN_OPTIMAL_SPEED


#: The published reference the benchmark compares with (``<benchmarks>/README.md``): ROS DWA on a Clearpath Jackal
#: at most 0.5 m/s, the 50 evaluation worlds, 10 runs each. Rates [-], score [-], mean time [s].
class PublishedResult(TypedDict):
    """A published benchmark result: the robot and protocol, rates [-], the BARN score [-] and the time [s]."""

    robot: str
    success: float
    collision: float
    timeout: float
    score: float
    time: float


PUBLISHED_DWA: PublishedResult = {
    'robot': 'Jackal, 50 evaluation worlds x 10 runs',
    'success': 0.88,
    'collision': 0.048,
    'timeout': 0.072,
    'score': 0.169,
    'time': 33.5,
}
_FILE = re.compile(r'barn_(\d+)\.json$')


def _triple(data, keys: tuple[str, str, str], source: str) -> tuple[float, float, float]:
    """Three numbers of a JSON object, by key (start: x, y, yaw; goal: x, y, tolerance)."""
    first, second, third = (_number(data, k, source) for k in keys)
    return first, second, third


def barn_dir() -> Path:
    """The BARN folder: ``barn/`` under :func:`vphmpc_ros.bench.benchmarks_dir`."""
    return benchmarks_dir() / 'barn'


def barn_score(success: bool, actual_time: float, optimal_path_length: float) -> float:
    """BARN challenge score of one run: ``success * OT / clip(AT, 2 OT, 8 OT)``, ``OT = L / 2 m/s``.
    ``actual_time`` AT [s] (ignored, may be NaN, for a failed run), ``optimal_path_length`` L [m] > 0 -> [-].
    """
    if not (math.isfinite(optimal_path_length) and optimal_path_length > 0.0):
        raise ValueError(f'barn_score: optimal_path_length must be > 0 m, got {optimal_path_length!r}')
    if not success:
        return 0.0
    if not (math.isfinite(actual_time) and actual_time >= 0.0):
        raise ValueError(f'barn_score: a successful run needs a finite time >= 0 s, got {actual_time!r}')
    optimal_time = optimal_path_length / BARN_OPTIMAL_SPEED
    return optimal_time / min(max(actual_time, 2.0 * optimal_time), 8.0 * optimal_time)


def _number(data: dict, key: str, source: str) -> float:
    value = data.get(key) if isinstance(data, dict) else None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise BenchmarkDataError(f'{source}: field {key!r} must be a finite number, got {value!r}')
    return float(value)


def load_barn_world(path: str | Path, vehicle: str = BARN_VEHICLE) -> dict:
    """One BARN json file -> a benchmark scenario dict (suite and family ``barn``). Raises
    :class:`vphmpc_ros.bench.BenchmarkDataError` naming the file and the field when it is unreadable or broken.
    """
    path = Path(path)
    source = str(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise BenchmarkDataError(f'{source}: cannot read BARN world: {exc}') from exc
    if not isinstance(data, dict):
        raise BenchmarkDataError(f'{source}: expected a JSON object')
    for key in ('start', 'goal', 'cylinders'):
        if key not in data:
            raise BenchmarkDataError(f'{source}: missing field {key!r}')
    start = _triple(data['start'], ('x', 'y', 'yaw'), f'{source}: start')
    goal = _triple(data['goal'], ('x', 'y', 'tolerance'), f'{source}: goal')
    cylinders = data['cylinders']
    if not isinstance(cylinders, list):
        raise BenchmarkDataError(f"{source}: field 'cylinders' must be a list of [x, y, radius]")
    obstacles = []
    for i, item in enumerate(cylinders):
        if (
            not isinstance(item, list)
            or len(item) != 3
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in item)
            or item[2] <= 0.0
        ):
            raise BenchmarkDataError(f'{source}: field cylinders[{i}] must be [x, y, radius > 0], got {item!r}')
        obstacles.append({'type': 'cylinder', 'x': float(item[0]), 'y': float(item[1]), 'radius': float(item[2])})
    optimal = _number(data, 'optimal_path_length', source)
    time_limit = _number(data, 'time_limit', source)
    given_name = data.get('name')
    name = given_name if isinstance(given_name, str) and given_name else path.stem
    return make_scenario(
        name,
        vehicle=vehicle,
        time_limit=time_limit,
        start=start,
        goal=goal,
        suite='barn',
        family='barn',
        obstacles=obstacles,
        description=str(data.get('source', '')),
        reference_path_length=optimal,
        source=source,
    )


def barn_files(directory: str | Path | None = None) -> list[Path]:
    """The ``barn_<i>.json`` files of ``directory`` (default :func:`barn_dir`), by increasing world index."""
    folder = Path(directory) if directory is not None else barn_dir()
    if not folder.is_dir():
        raise BenchmarkDataError(f'{folder}: no BARN folder (set VPHMPC_BENCHMARKS_DIR?)')
    files = [p for p in folder.iterdir() if _FILE.search(p.name)]
    return sorted(files, key=_world_index)


def _world_index(path: Path) -> int:
    """The i of ``barn_<i>.json``."""
    match = _FILE.search(path.name)
    if match is None:
        raise BenchmarkDataError(f'{path}: not a BARN world file name (barn_<i>.json)')
    return int(match.group(1))


def load_barn_suite(
    directory: str | Path | None = None, limit: int | None = None, vehicle: str = BARN_VEHICLE
) -> list[dict]:
    """Every BARN world of ``directory`` (default :func:`barn_dir`) as scenario dicts, by world index; the first
    ``limit`` only when given.
    """
    files = barn_files(directory)
    return [load_barn_world(p, vehicle) for p in (files if limit is None else files[:limit])]
