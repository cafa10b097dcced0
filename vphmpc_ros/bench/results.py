"""Benchmark results: one row per (suite, scenario, controller, seed) episode, the ``results.csv`` file and the
resume logic. Pure Python (csv, math).

Rows are written one by one as episodes finish (flushed, so an interrupted run keeps every finished episode) and
read back typed. A row's :attr:`EpisodeRow.key` identifies its episode: a re-run with the same ``--out`` skips
every planned episode whose key is already in the file (:func:`pending`).

Missing numbers (an episode that could not run, a scenario without L*, a non-BARN scenario's score) are empty
cells, read back as NaN (floats) or None (counts); ``inf`` (e.g. the clearance of a run that never saw an
obstacle) is written as ``inf``.

Per episode beyond the runner's own numbers (which include the steering statistics of
:class:`vphmpc_ros.apps.runner.SteeringStats`: RMS Δδ and total steering travel Σ|Δδ|, over all control steps and
over forward-tracking ones only, and the reversing steps): the feasibility oracle's verdict on the scenario
(``feasible``: yes, no, unknown, or empty when the oracle did not run; its path length), the share of the commands
the simulator acted on that reverse and the number of switches into reversing (recoveries), and, for every episode
that did not reach the goal, the ``vphmpc-run`` command that replays it with a bag.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from vphmpc_ros.bench.barn import barn_score
from vphmpc_ros.bench.oracle import FEASIBLE_VALUES

RESULTS_FILE = 'results.csv'
OUTCOMES = ('reached', 'collision', 'timeout', 'stuck', 'error')
BARN_KIND = 'barn'  # EpisodeSpec.kind of BARN-format suites: their rows carry the challenge score
SCENARIO_DIR = 'scenarios'  # under --out: the simulator's YAML of every planned scenario, by suite
_UNSAFE = re.compile(r'[^A-Za-z0-9_.-]+')


def safe_name(name: str) -> str:
    """``name`` usable as one file-name component (runs of other characters become ``_``)."""
    return _UNSAFE.sub('_', name).strip('._') or 'unnamed'


def scenario_file_name(suite: str, scenario: str, scenario_dir: str = SCENARIO_DIR) -> str:
    """Where the scenario file of a row is, relative to the output folder: ``<dir>/<suite>/<scenario>.yaml``, each
    made file-name safe (as :func:`vphmpc_ros.bench.suites.plan_episodes` writes them).
    """
    return f'{scenario_dir}/{safe_name(suite)}/{safe_name(scenario)}.yaml'


def replay_command(suite: str, scenario: str, controller: str, seed: int, scenario_dir: str = SCENARIO_DIR) -> str:
    """The ``vphmpc-run`` command that replays an episode with a bag, run from the output folder."""
    return (
        f'vphmpc-run --scenario {scenario_file_name(suite, scenario, scenario_dir)} --controller {controller} '
        f'--seed {seed} --record bag'
    )


@dataclass(frozen=True)
class EpisodeSpec:
    """One planned episode: which scenario file, which controller, and the metadata its row carries."""

    suite: str  # suite label: builtin, barn, mrpb or a data folder's name
    kind: str  # data format: builtin, barn or mrpb
    family: str
    scenario: str  # scenario name, unique within its suite
    controller: str
    seed: int
    scenario_file: str  # the simulator's YAML (absolute path)
    reference_path_length: float  # [m] L*, NaN when the scenario has none
    time_limit: float  # [s] simulated
    feasible: str = ''  # the feasibility oracle's verdict (yes | no | unknown), empty when it did not run
    oracle_path_length: float = math.nan  # [m] the oracle's path length (NaN unless feasible)

    @property
    def key(self) -> tuple[str, str, str, int]:
        """(suite, scenario, controller, seed): what identifies the episode in ``results.csv``."""
        return (self.suite, self.scenario, self.controller, self.seed)

    @property
    def slug(self) -> str:
        """A file-name-safe identifier: ``<scenario>__<controller>__s<seed>`` (files live under ``<suite>/``)."""
        return f'{self.scenario}__{self.controller}__s{self.seed}'


@dataclass
class EpisodeRow:
    """One line of ``results.csv``. Times [s], lengths [m], angles [deg], latency [ms]."""

    suite: str
    family: str
    scenario: str
    controller: str
    seed: int
    outcome: str  # reached | collision | timeout | stuck | error
    time: float = math.nan  # [s] sim time at the end of the episode
    path_length: float = math.nan  # [m] travelled
    reference_path_length: float = math.nan  # [m] L*
    path_length_ratio: float = math.nan  # [-] travelled / L*
    min_clearance: float = math.nan  # [m] smallest body-obstacle distance (inf: none seen)
    rms_delta_steering_deg: float = math.nan  # [deg] RMS of the steering change per control step
    rms_delta_steering_forward_deg: float = math.nan  # [deg] ... over forward-tracking steps only (speed > 0)
    steering_travel_deg: float = math.nan  # [deg] total steering travel, sum of |Δδ| over all control steps
    steering_travel_forward_deg: float = math.nan  # [deg] ... over forward-tracking steps only
    rate_limit_violations: int | None = None  # control steps over the vehicle's steering-rate limit
    max_abs_steering_rate_deg_s: float = math.nan  # [deg/s]
    latency_p99_ms: float = math.nan  # [ms] controller (mpc_node) compute time, p99 over the episode
    missed_deadlines: int | None = None  # lock-step deadlines the simulator saw missed
    barn_score: float = math.nan  # [-] BARN challenge score (BARN suites only)
    feasible: str = ''  # the oracle's verdict on the scenario: yes | no | unknown, empty when it did not run
    oracle_path_length: float = math.nan  # [m] the oracle's path length (NaN unless feasible)
    reversing_share: float = math.nan  # [-] share of the commands acted on with speed < 0
    recoveries: int | None = None  # switches from forward or standing into reversing
    reversing_steps: int | None = None  # commands acted on with speed < 0
    error: str = ''  # why the episode could not run, or what went wrong in it
    wall_time: float = math.nan  # [s] wall clock of the episode
    replay: str = ''  # the vphmpc-run command replaying the episode with a bag (episodes that did not reach)

    @property
    def key(self) -> tuple[str, str, str, int]:
        """(suite, scenario, controller, seed), as :attr:`EpisodeSpec.key`."""
        return (self.suite, self.scenario, self.controller, self.seed)


FIELDS: tuple[str, ...] = tuple(f.name for f in fields(EpisodeRow))
_TYPES = {f.name: f.type for f in fields(EpisodeRow)}


class ResultsFileError(ValueError):
    """``results.csv`` cannot be used (unreadable, other columns, a broken row); the message names the line."""


def _finite(value) -> float:
    """A JSON number (or None) -> float, NaN for None or anything unparsable."""
    try:
        return math.nan if value is None else float(value)
    except (TypeError, ValueError):
        return math.nan


def path_length_ratio(path_length: float, reference: float) -> float:
    """Travelled / L* [-]; NaN when either is unknown or L* is not > 0."""
    if math.isfinite(path_length) and math.isfinite(reference) and reference > 0.0:
        return path_length / reference
    return math.nan


def episode_barn_score(spec: EpisodeSpec, outcome: str, time: float) -> float:
    """The BARN challenge score of an episode of a BARN suite (NaN for other suites and without L*). An episode
    that could not run (``error``) scores 0, as every failure does.
    """
    if spec.kind != BARN_KIND or not math.isfinite(spec.reference_path_length):
        return math.nan
    return barn_score(outcome == 'reached', time, spec.reference_path_length)


def reversing_statistics(result: dict) -> tuple[float, int | None]:
    """(share of reversing commands [-], recoveries) from the commands the simulator acted on (the runner's result:
    ``sim.commands.rows`` of (stamp [s], steering [rad], speed [m/s]), in stamp order). A command reverses when
    its speed is < 0; a recovery is a reversing command after a forward or standing one (or as the first command).
    (NaN, None) when the result lists no commands.
    """
    commands = (result.get('sim') or {}).get('commands') or {}
    rows = commands.get('rows') or []
    try:
        table = np.array(rows, dtype=float).reshape(-1, 3)
    except ValueError:
        return math.nan, None
    if table.shape[0] == 0:
        return math.nan, None
    speed = table[np.argsort(table[:, 0], kind='stable'), 2]
    reversing = speed < 0.0
    starts = reversing & ~np.concatenate(([False], reversing[:-1]))
    return float(reversing.mean()), int(starts.sum())


def row_from_result(spec: EpisodeSpec, result: dict) -> EpisodeRow:
    """The row of an episode from the runner's JSON result (``vphmpc-run --out``, NaN written as null)."""
    reported = result.get('outcome')
    outcome = reported if isinstance(reported, str) and reported in OUTCOMES else 'error'
    steering = result.get('steering') or {}
    latency = (result.get('latency_ms') or {}).get('mpc_node') or {}
    time = _finite(result.get('time'))
    path = _finite(result.get('path_length'))
    clearance = result.get('min_clearance')
    violations = steering.get('rate_limit_violations')
    reversing_steps = steering.get('reversing_steps')
    deadlines = result.get('missed_deadlines')
    error = str(result.get('error') or '')
    if outcome == 'error' and not error:
        error = 'the runner reported no outcome'
    share, recoveries = reversing_statistics(result)
    return EpisodeRow(
        suite=spec.suite,
        family=spec.family,
        scenario=spec.scenario,
        controller=spec.controller,
        seed=spec.seed,
        outcome=outcome,
        time=time,
        path_length=path,
        reference_path_length=spec.reference_path_length,
        path_length_ratio=path_length_ratio(path, spec.reference_path_length),
        # the simulator writes no clearance (null) when no obstacle was ever within its measuring range
        min_clearance=math.inf if clearance is None and outcome != 'error' else _finite(clearance),
        rms_delta_steering_deg=_finite(steering.get('rms_delta_steering_deg')),
        rms_delta_steering_forward_deg=_finite(steering.get('rms_delta_steering_forward_deg')),
        steering_travel_deg=_finite(steering.get('steering_travel_deg')),
        steering_travel_forward_deg=_finite(steering.get('steering_travel_forward_deg')),
        rate_limit_violations=None if violations is None else int(violations),
        max_abs_steering_rate_deg_s=_finite(steering.get('max_abs_steering_rate_deg_s')),
        latency_p99_ms=_finite(latency.get('p99')),
        missed_deadlines=None if deadlines is None else int(deadlines),
        barn_score=episode_barn_score(spec, outcome, time),
        feasible=spec.feasible,
        oracle_path_length=spec.oracle_path_length,
        reversing_share=share,
        recoveries=recoveries,
        reversing_steps=None if reversing_steps is None else int(reversing_steps),
        error=error,
        wall_time=_finite(result.get('wall_time')),
        replay='' if outcome == 'reached' else replay_command(spec.suite, spec.scenario, spec.controller, spec.seed),
    )


def error_row(spec: EpisodeSpec, message: str, wall_time: float = math.nan) -> EpisodeRow:
    """The row of an episode that could not run or whose runner crashed: outcome ``error`` and the message."""
    return EpisodeRow(
        suite=spec.suite,
        family=spec.family,
        scenario=spec.scenario,
        controller=spec.controller,
        seed=spec.seed,
        outcome='error',
        reference_path_length=spec.reference_path_length,
        barn_score=episode_barn_score(spec, 'error', math.nan),
        feasible=spec.feasible,
        oracle_path_length=spec.oracle_path_length,
        error=message,
        wall_time=wall_time,
        replay=replay_command(spec.suite, spec.scenario, spec.controller, spec.seed),
    )


# --- the CSV file ---------------------------------------------------------------------------------------------


def _cell(value) -> str:
    if value is None:
        return ''
    if isinstance(value, float):
        if math.isnan(value):
            return ''
        return repr(value) if math.isinf(value) else f'{value:.6g}'
    return str(value).replace('\n', ' ')


def _parse(name: str, text: str, where: str):
    kind = _TYPES[name]
    try:
        if kind == 'str':
            return text
        if kind == 'int':
            return int(text)
        if kind == 'int | None':
            return None if text == '' else int(text)
        return math.nan if text == '' else float(text)
    except ValueError:
        raise ResultsFileError(f'{where}: column {name!r}: cannot read {text!r}') from None


def row_to_cells(row: EpisodeRow) -> list[str]:
    """The row as CSV cells, in :data:`FIELDS` order."""
    return [_cell(getattr(row, name)) for name in FIELDS]


def row_from_cells(cells: dict[str, str], where: str = 'results.csv') -> EpisodeRow:
    """A CSV record (column -> text) -> :class:`EpisodeRow`; :class:`ResultsFileError` naming ``where`` and the
    column when a cell cannot be read or the outcome is unknown.
    """
    row = EpisodeRow(**{name: _parse(name, cells.get(name) or '', where) for name in FIELDS})
    if row.outcome not in OUTCOMES:
        raise ResultsFileError(f"{where}: column 'outcome': unknown outcome {row.outcome!r}")
    if row.feasible not in ('', *FEASIBLE_VALUES):
        raise ResultsFileError(f"{where}: column 'feasible': expected yes, no, unknown or empty, got {row.feasible!r}")
    return row


def read_rows(path: str | Path) -> list[EpisodeRow]:
    """Every row of a ``results.csv`` (none when the file does not exist). :class:`ResultsFileError` when its
    header is not :data:`FIELDS` (a file from another version: use another ``--out``) or a row is broken.
    """
    path = Path(path)
    if not path.exists():
        return []
    try:
        with path.open(newline='') as handle:
            reader = csv.DictReader(handle)
            if reader.fieldnames is None:
                return []
            if tuple(reader.fieldnames) != FIELDS:
                raise ResultsFileError(
                    f'{path}: its columns are not those of this version of vphmpc-bench '
                    f'(expected {",".join(FIELDS)}); use another --out'
                )
            return [row_from_cells(cells, f'{path}, line {reader.line_num}') for cells in reader]
    except (OSError, csv.Error, UnicodeDecodeError) as exc:
        raise ResultsFileError(f'{path}: cannot read: {exc}') from exc


def write_rows(path: str | Path, rows: list[EpisodeRow]) -> None:
    """(Re)write ``path`` with the header and ``rows``."""
    with Path(path).open('w', newline='') as handle:
        writer = csv.writer(handle)
        writer.writerow(FIELDS)
        writer.writerows(row_to_cells(row) for row in rows)


def append_row(path: str | Path, row: EpisodeRow) -> None:
    """Append one row (the header first when the file is new or empty), flushed to disk at once."""
    path = Path(path)
    new = not path.exists() or path.stat().st_size == 0
    with path.open('a', newline='') as handle:
        writer = csv.writer(handle)
        if new:
            writer.writerow(FIELDS)
        writer.writerow(row_to_cells(row))


def with_oracle(
    rows: list[EpisodeRow], verdicts: dict[tuple[str, str], tuple[str, float]]
) -> tuple[list[EpisodeRow], bool]:
    """``rows`` with ``feasible`` and ``oracle_path_length`` set from ``verdicts`` ((suite, scenario) -> (verdict,
    path length [m])) where they have one, and whether that changed any row.
    """
    out, changed = [], False
    for row in rows:
        verdict = verdicts.get((row.suite, row.scenario))
        if verdict is not None:
            same_length = row.oracle_path_length == verdict[1] or (
                math.isnan(row.oracle_path_length) and math.isnan(verdict[1])
            )
            if row.feasible != verdict[0] or not same_length:
                row = replace(row, feasible=verdict[0], oracle_path_length=verdict[1])
                changed = True
        out.append(row)
    return out, changed


def pending(plan: list[EpisodeSpec], done: list[EpisodeRow]) -> list[EpisodeSpec]:
    """The planned episodes without a row in ``done``, in plan order, each once."""
    finished = {row.key for row in done}
    seen: set[tuple] = set()
    todo = []
    for spec in plan:
        if spec.key not in finished and spec.key not in seen:
            seen.add(spec.key)
            todo.append(spec)
    return todo
