"""Benchmark aggregation and the markdown report (``summary.md``). Pure Python and numpy.

Definitions (also printed in the report):

- rates (success = reached, collision, timeout, stuck, error) are shares of all episodes of a suite and controller;
- success over feasible: reached / episodes among the scenarios the feasibility oracle (Hybrid A* on the true world,
  :mod:`vphmpc_ros.bench.oracle`) found a path for; ``-`` when the oracle did not run;
- time and path-length ratio (travelled / L*) are over the *reached* episodes only (a timeout's time is the limit,
  a collision's path is cut short);
- minimum clearance, RMS Δδ, rate-limit violations and controller latency are over the episodes that ran
  (outcome not ``error``): clearance as the smallest and the median of the per-episode minima, RMS Δδ as the mean
  of the per-episode RMS, violations as the total count of control steps over the steering-rate limit, latency as
  the median and the largest of the per-episode p99 of mpc_node's compute time;
- reversing share (of the commands acted on, speed < 0) and recoveries (switches into reversing): per-episode
  means over the episodes that ran;
- RMS Δδ over forward-tracking steps (both commands with speed > 0), total steering travel Σ|Δδ| (all steps /
  forward-tracking steps) and reversing steps (commands with speed < 0): per-episode means over the episodes that
  ran;
- BARN score: the mean of the per-episode challenge scores, failures (errors included) scoring 0, as the
  challenge counts them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from vphmpc_ros.bench.barn import PUBLISHED_DWA
from vphmpc_ros.bench.results import EpisodeRow, replay_command
from vphmpc_ros.core.registry import CONTROLLER_NAMES

CONTROLLER_ORDER = CONTROLLER_NAMES  # the registry's order
MAX_FAILURES_LISTED = 40


@dataclass(frozen=True)
class GroupStats:
    """Aggregates of the episodes of one suite and controller (definitions in the module docstring)."""

    suite: str
    controller: str
    episodes: int
    reached: int
    collision: int
    timeout: int
    error: int
    time_mean: float  # [s]
    time_median: float  # [s]
    ratio_mean: float  # [-]
    ratio_median: float  # [-]
    clearance_min: float  # [m]
    clearance_median: float  # [m]
    rms_delta_steering_mean: float  # [deg]
    rate_limit_violations: int
    latency_p99_median: float  # [ms]
    latency_p99_max: float  # [ms]
    missed_deadlines: int
    barn_score_mean: float  # [-] NaN outside BARN suites
    stuck: int = 0
    feasible_episodes: int = 0  # episodes of scenarios the oracle judged feasible
    feasible_reached: int = 0  # ... of which reached
    reversing_share_mean: float = math.nan  # [-]
    recoveries_mean: float = math.nan  # [-] per episode
    rms_delta_steering_forward_mean: float = math.nan  # [deg]
    steering_travel_mean: float = math.nan  # [deg] per episode
    steering_travel_forward_mean: float = math.nan  # [deg] per episode
    reversing_steps_mean: float = math.nan  # [-] per episode

    def rate(self, count: int) -> float:
        """``count`` as a share of the episodes."""
        return count / self.episodes if self.episodes else math.nan

    @property
    def success_rate(self) -> float:
        """Reached / episodes."""
        return self.rate(self.reached)

    @property
    def feasible_success_rate(self) -> float:
        """Reached / episodes over the oracle-feasible scenarios (NaN without any)."""
        return self.feasible_reached / self.feasible_episodes if self.feasible_episodes else math.nan


def _finite(values: Iterable[float]) -> np.ndarray:
    return np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)


def _mean(values: Iterable[float]) -> float:
    a = _finite(values)
    return float(a.mean()) if a.size else math.nan


def _median(values: Iterable[float]) -> float:
    a = _finite(values)
    return float(np.median(a)) if a.size else math.nan


def _not_nan(values: Iterable[float]) -> np.ndarray:
    """Values that are numbers, inf included (a clearance of inf: no obstacle was ever near)."""
    return np.array([v for v in values if v is not None and not math.isnan(v)], dtype=float)


def ordered(items: Iterable[str], preferred: tuple[str, ...] = ()) -> list[str]:
    """The distinct ``items``: those in ``preferred`` first in that order, then the others in first-seen order."""
    seen = list(dict.fromkeys(items))
    return [p for p in preferred if p in seen] + [s for s in seen if s not in preferred]


def group_stats(suite: str, controller: str, rows: list[EpisodeRow]) -> GroupStats:
    """Aggregate the ``rows`` of one suite and controller."""
    count = {o: sum(r.outcome == o for r in rows) for o in ('reached', 'collision', 'timeout', 'stuck', 'error')}
    reached = [r for r in rows if r.outcome == 'reached']
    ran = [r for r in rows if r.outcome != 'error']
    clearance = _not_nan(r.min_clearance for r in ran)
    latency = _finite(r.latency_p99_ms for r in ran)
    scores = _finite(r.barn_score for r in rows)
    feasible = [r for r in rows if r.feasible == 'yes']
    return GroupStats(
        suite=suite,
        controller=controller,
        episodes=len(rows),
        **count,
        time_mean=_mean(r.time for r in reached),
        time_median=_median(r.time for r in reached),
        ratio_mean=_mean(r.path_length_ratio for r in reached),
        ratio_median=_median(r.path_length_ratio for r in reached),
        clearance_min=float(clearance.min()) if clearance.size else math.nan,
        clearance_median=float(np.median(clearance)) if clearance.size else math.nan,
        rms_delta_steering_mean=_mean(r.rms_delta_steering_deg for r in ran),
        rate_limit_violations=sum(r.rate_limit_violations or 0 for r in ran),
        latency_p99_median=float(np.median(latency)) if latency.size else math.nan,
        latency_p99_max=float(latency.max()) if latency.size else math.nan,
        missed_deadlines=sum(r.missed_deadlines or 0 for r in ran),
        barn_score_mean=float(scores.mean()) if scores.size else math.nan,
        feasible_episodes=len(feasible),
        feasible_reached=sum(r.outcome == 'reached' for r in feasible),
        reversing_share_mean=_mean(r.reversing_share for r in ran),
        recoveries_mean=_mean(float(r.recoveries) for r in ran if r.recoveries is not None),
        rms_delta_steering_forward_mean=_mean(r.rms_delta_steering_forward_deg for r in ran),
        steering_travel_mean=_mean(r.steering_travel_deg for r in ran),
        steering_travel_forward_mean=_mean(r.steering_travel_forward_deg for r in ran),
        reversing_steps_mean=_mean(float(r.reversing_steps) for r in ran if r.reversing_steps is not None),
    )


def aggregate(rows: list[EpisodeRow]) -> list[GroupStats]:
    """One :class:`GroupStats` per suite and controller: suites in first-seen order, controllers in
    :data:`CONTROLLER_ORDER` (others after, first-seen).
    """
    stats = []
    for suite in ordered(r.suite for r in rows):
        in_suite = [r for r in rows if r.suite == suite]
        for controller in ordered((r.controller for r in in_suite), CONTROLLER_ORDER):
            stats.append(group_stats(suite, controller, [r for r in in_suite if r.controller == controller]))
    return stats


def family_success(rows: list[EpisodeRow]) -> dict[tuple[str, str], dict[str, tuple[int, int]]]:
    """(suite, family) -> controller -> (reached, episodes), in first-seen order."""
    table: dict[tuple[str, str], dict[str, tuple[int, int]]] = {}
    for row in rows:
        cell = table.setdefault((row.suite, row.family), {})
        reached, total = cell.get(row.controller, (0, 0))
        cell[row.controller] = (reached + (row.outcome == 'reached'), total + 1)
    return table


# --- formatting ------------------------------------------------------------------------------------------------


def fmt(value: float, digits: int = 2) -> str:
    """A number for a table: ``-`` when unknown, ``inf`` as such, else ``digits`` decimals."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return '-'
    if math.isinf(value):
        return 'inf'
    return f'{value:.{digits}f}'


def pair(a: float, b: float, digits: int = 2) -> str:
    """``a / b``, or one ``-`` when both are unknown."""
    if all(v is None or (isinstance(v, float) and math.isnan(v)) for v in (a, b)):
        return '-'
    return f'{fmt(a, digits)} / {fmt(b, digits)}'


def _table(header: list[str], lines: list[list[str]]) -> list[str]:
    return [
        '| ' + ' | '.join(header) + ' |',
        '|' + '|'.join('---' for _ in header) + '|',
        *('| ' + ' | '.join(line) + ' |' for line in lines),
    ]


def suite_table(stats: list[GroupStats]) -> list[str]:
    """The per-controller table of one suite (markdown lines)."""
    header = [
        'controller',
        'episodes',
        'success',
        'success over feasible',
        'collision',
        'timeout',
        'stuck',
        'error',
        'time mean / median [s]',
        'path ratio mean / median',
        'min clearance min / median [m]',
        'RMS Δδ mean [deg]',
        'rate-limit violations',
        'latency p99 median / max [ms]',
        'reversing share / recoveries mean',
        'RMS Δδ forward mean [deg]',
        'steering travel mean all / forward [deg]',
        'reversing steps mean',
    ]
    lines = [
        [
            s.controller,
            str(s.episodes),
            fmt(s.success_rate),
            f'{fmt(s.feasible_success_rate)} of {s.feasible_episodes}' if s.feasible_episodes else '-',
            fmt(s.rate(s.collision)),
            fmt(s.rate(s.timeout)),
            fmt(s.rate(s.stuck)),
            fmt(s.rate(s.error)),
            pair(s.time_mean, s.time_median, 1),
            pair(s.ratio_mean, s.ratio_median),
            pair(s.clearance_min, s.clearance_median),
            fmt(s.rms_delta_steering_mean, 3),
            str(s.rate_limit_violations),
            pair(s.latency_p99_median, s.latency_p99_max),
            pair(s.reversing_share_mean, s.recoveries_mean),
            fmt(s.rms_delta_steering_forward_mean, 3),
            pair(s.steering_travel_mean, s.steering_travel_forward_mean, 1),
            fmt(s.reversing_steps_mean, 1),
        ]
        for s in stats
    ]
    return _table(header, lines)


def oracle_line(rows: list[EpisodeRow], suite: str) -> str:
    """How the oracle judged the scenarios of one suite (one markdown line), or '' when it did not run."""
    verdicts = {r.scenario: r.feasible for r in rows if r.suite == suite}
    if not any(verdicts.values()):
        return ''
    count = {v: sum(f == v for f in verdicts.values()) for v in ('yes', 'no', 'unknown', '')}
    text = (
        f'Feasibility oracle (Hybrid A* of the car on the true world): {count["yes"]} of {len(verdicts)} scenarios '
        f'feasible, {count["no"]} infeasible, {count["unknown"]} unknown (search budget exhausted)'
    )
    return text + (f', {count[""]} not judged.' if count[''] else '.')


def family_table(rows: list[EpisodeRow], suite: str) -> list[str]:
    """Success per family of one suite: ``reached/episodes`` per controller (markdown lines)."""
    in_suite = [r for r in rows if r.suite == suite]
    controllers = ordered((r.controller for r in in_suite), CONTROLLER_ORDER)
    table = family_success(in_suite)
    lines = []
    for (_, family), cells in table.items():
        lines.append([family] + [f'{cells[c][0]}/{cells[c][1]}' if c in cells else '-' for c in controllers])
    return _table(['family', *controllers], lines)


def barn_table(stats: list[GroupStats]) -> list[str]:
    """The BARN suite against the published DWA result (markdown lines)."""
    dwa = PUBLISHED_DWA
    lines = [
        [
            f'published ROS DWA ({dwa["robot"]})',
            fmt(dwa['success']),
            fmt(dwa['collision'], 3),
            fmt(dwa['timeout'], 3),
            fmt(dwa['score'], 3),
            fmt(dwa['time'], 1),
        ]
    ]
    lines += [
        [
            s.controller,
            fmt(s.success_rate),
            fmt(s.rate(s.collision), 3),
            fmt(s.rate(s.timeout), 3),
            fmt(s.barn_score_mean, 3),
            fmt(s.time_mean, 1),
        ]
        for s in stats
    ]
    return _table(['', 'success', 'collision', 'timeout', 'score', 'mean time [s]'], lines)


def failure_table(rows: list[EpisodeRow], scenario_dir: str) -> list[str]:
    """The episodes that did not reach the goal (at most :data:`MAX_FAILURES_LISTED`; every one has its command in
    results.csv's ``replay`` column), each with the command that replays it with a bag.
    """
    failed = [r for r in rows if r.outcome != 'reached']
    lines = []
    for r in failed[:MAX_FAILURES_LISTED]:
        command = r.replay or replay_command(r.suite, r.scenario, r.controller, r.seed, scenario_dir)
        lines.append(
            [
                r.suite,
                r.family,
                r.scenario,
                r.controller,
                r.outcome,
                r.feasible or '-',
                fmt(r.time, 1),
                r.error.replace('|', '/')[:120] or '-',
                f'`{command}`',
            ]
        )
    header = ['suite', 'family', 'scenario', 'controller', 'outcome', 'feasible', 'time [s]', 'error', 'replay']
    out = _table(header, lines)
    if len(failed) > MAX_FAILURES_LISTED:
        out.append(f'\n... and {len(failed) - MAX_FAILURES_LISTED} more (see the replay column of results.csv).')
    return out


@dataclass(frozen=True)
class RunInfo:
    """What produced a report: the command, the commit, when, where, and how much of it this run did."""

    command: str
    commit: str  # hash, with a note when the tree had uncommitted changes
    date: str  # ISO 8601
    jobs: int
    cpus: int
    wall_time: float  # [s] of this run
    ran: int  # episodes run by this invocation
    skipped: int  # planned episodes already in results.csv
    scenario_dir: str = 'scenarios'  # where the scenario files are, relative to the report
    overrides: str = 'none (the config files)'  # the parameter overrides of every episode (--param, --params-file)


def summary_markdown(rows: list[EpisodeRow], info: RunInfo, barn_suites: set[str] | None = None) -> str:
    """The report: run information, definitions, then per suite the controller table, success per family and (for
    BARN suites, those with scores or named in ``barn_suites``) the comparison with the published DWA, and the
    list of failed episodes.
    """
    stats = aggregate(rows)
    barn_suites = set(barn_suites or ()) | {s.suite for s in stats if math.isfinite(s.barn_score_mean)}
    lines = [
        '# vphmpc-bench report',
        '',
        f'- command: `{info.command}`',
        f'- commit: `{info.commit}`',
        f'- date: {info.date}; {info.cpus} CPU cores, {info.jobs} parallel episodes',
        f'- parameter overrides: {info.overrides}',
        f'- this run: {info.ran} episodes run in {info.wall_time / 60.0:.1f} min, {info.skipped} already in '
        f'results.csv; the report covers all {len(rows)} rows of results.csv',
        '',
        'Success, collision, timeout, stuck and error are shares of all episodes; success over feasible is '
        'reached / episodes among the scenarios the feasibility oracle found a path for (out of how many). Time '
        "and path ratio (travelled / L*, the A* reference path or the data set's own) are over reached episodes "
        'only. Clearance, RMS Δδ (the change of the steering angle per control step), rate-limit violations '
        "(control steps faster than the vehicle's steering-rate limit), controller latency (p99 of mpc_node's "
        'compute time per episode), the reversing share (commands with speed < 0) and recoveries (switches into '
        'reversing), RMS Δδ over forward-tracking steps (both commands with speed > 0), the total steering '
        'travel Σ|Δδ| (all steps / forward-tracking steps) and the reversing steps (commands with speed < 0) '
        'are over the episodes that ran (per-episode means).',
        '',
    ]
    for suite in ordered(s.suite for s in stats):
        in_suite = [s for s in stats if s.suite == suite]
        scenarios = len({r.scenario for r in rows if r.suite == suite})
        oracle = oracle_line(rows, suite)
        lines += [
            f'## {suite} ({scenarios} scenario{"" if scenarios == 1 else "s"})',
            '',
            *([oracle, ''] if oracle else []),
            *suite_table(in_suite),
            '',
            '### Success per family (reached / episodes)',
            '',
            *family_table(rows, suite),
            '',
        ]
        if suite in barn_suites:
            lines += [
                '### BARN challenge score',
                '',
                *barn_table(in_suite),
                '',
                'The published result is ROS DWA on a Clearpath Jackal (differential drive, 0.51 m x 0.43 m, '
                'at most 0.5 m/s) over the 50 evaluation worlds, 10 runs each; here the F1TENTH car '
                '(car-like) drives the other 250 worlds, one run each. '
                'Score = success * OT / clip(AT, 2 OT, 8 OT), OT = L / 2 m/s.',
                '',
            ]
    failed = [r for r in rows if r.outcome != 'reached']
    lines += [f'## Episodes that did not reach the goal ({len(failed)})', '']
    if failed:
        lines += [
            'Replay one with a rosbag2, from the output folder, with the command in its row.',
            '',
            *failure_table(rows, info.scenario_dir),
        ]
    else:
        lines.append('None.')
    return '\n'.join(lines) + '\n'
