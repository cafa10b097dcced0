"""``vphmpc-bench``: run every (scenario, controller) episode of benchmark suites and report on them.

The episodes run on ``--jobs`` long-lived stacks at a time (:mod:`vphmpc_ros.bench.worker`): each stack is the
stack of ``vphmpc-run`` (sim_node, vph_node, mpc_node; ``--layout``: in one process on one executor, the default,
or each node a process) for one controller, in its own DDS domain (localhost only), and runs one episode after
another, each begun by sim_node's ``scenario``/``seed``/``result_path`` parameters; a stack that crashes or hangs
gives its episode a row with outcome ``error`` and is replaced by a fresh one for the next episode.
``--fresh-processes`` (and ``--record``) runs every episode as a ``vphmpc-run`` of its own
(``python -m vphmpc_ros.apps.runner``), fresh processes each time; a crashed or failed runner gives an ``error``
row. Either way the other episodes go on. Every finished episode is appended to
``<out>/results.csv`` at once, so an interrupted run (Ctrl-C, SIGTERM, a reboot) is resumed by running the same
command again: episodes whose rows are in the file are skipped (``--retry-errors`` runs the ``error`` ones again).
At the end (also after Ctrl-C) it writes ``summary.md`` and the figures over all rows of ``results.csv``.

Before the episodes, the feasibility oracle (``--oracle``, on by default; :mod:`vphmpc_ros.bench.oracle`) judges
every planned scenario, ``--jobs`` at a time, through its cache (``--oracle-cache``, default ``<out>/oracle``): each
row carries its scenario's verdict and the summary the success over the feasible scenarios.

Output folder: ``results.csv``, ``summary.md``, ``*.png``; ``scenarios/<suite>/<name>.yaml`` (the simulator's
scenario files, to replay any episode with ``vphmpc-run``), ``episodes/<suite>/<episode>.json`` (the runner's full
results), ``logs/<suite>/<episode>/`` (the simulator's result file; with fresh processes the runner and node logs,
on a long-lived stack ``stack_logs.txt`` naming the stack's log folder ``logs/stacks/<job>_<n>_<controller>/``),
``oracle/`` (the oracle's cache), ``parameters.json`` (the ``--param``/``--params-file`` overrides of every episode,
also in the report: one folder holds one parameter set; a node that rejects them stops the run, exit 2) and, with
``--record``, ``bags/<suite>/<episode>/``.

Exit code 0 when every planned episode ran (whatever its outcome), 1 when some could not (rows with outcome
``error`` from this run), 2 for bad arguments or data, 130 when interrupted.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import functools
import hashlib
import json
import math
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from vphmpc_ros.apps.runner import LAYOUTS, RunnerError, parse_param, parse_params_file
from vphmpc_ros.bench import BenchmarkDataError
from vphmpc_ros.bench.figures import write_figures
from vphmpc_ros.bench.oracle import OracleParams, OracleResult, judge_files, write_oracle_table
from vphmpc_ros.bench.results import (
    RESULTS_FILE,
    EpisodeRow,
    EpisodeSpec,
    ResultsFileError,
    append_row,
    error_row,
    pending,
    read_rows,
    row_from_result,
    with_oracle,
    write_rows,
)
from vphmpc_ros.bench.suites import SCENARIO_DIR, SUITE_NAMES, load_suites, plan_episodes, safe_name
from vphmpc_ros.bench.summary import RunInfo, summary_markdown
from vphmpc_ros.core.registry import CONTROLLER_NAMES as CONTROLLERS
from vphmpc_ros.ros.processes import NodeProcess, python_module_command

SUMMARY_FILE = 'summary.md'
ORACLE_FILE = 'oracle.csv'  # the oracle's verdict on every planned scenario
PARAMETERS_FILE = 'parameters.json'  # the parameter overrides of the rows of results.csv
EPISODE_TIMEOUT_BASE = 60.0  # [s] wall clock granted to every episode (start-up and shut-down of four processes)
EPISODE_TIMEOUT_FACTOR = 3.0  # [s wall / s sim] on top, per second of the scenario's time limit
KILL_GRACE = 30.0  # [s] after the runner's own wall-clock timeout, before it is killed
STOP_GRACE = 20.0  # [s] for a runner to stop its nodes after SIGINT
POLL_PERIOD = 0.2  # [s]
POLL_PERIOD_STACKS = 0.02  # [s] a long-lived stack's episode takes a fraction of a second: look often
BENCH_LAYOUT = 'one-process'  # the long-lived stacks' (docs/benchmarks, "Long-lived stacks against fresh processes")
STACK_LOGS_FILE = 'stack_logs.txt'  # in an episode's log folder on a long-lived stack: where the stack's logs are
PROGRESS_WIDTH = 24  # [characters] of the bar


# --- progress ---------------------------------------------------------------------------------------------------


def format_duration(seconds: float) -> str:
    """``m:ss``, or ``h:mm:ss`` from one hour; ``?`` when unknown."""
    if not math.isfinite(seconds) or seconds < 0.0:
        return '?'
    total = int(round(seconds))
    hours, rest = divmod(total, 3600)
    minutes, secs = divmod(rest, 60)
    return f'{hours}:{minutes:02d}:{secs:02d}' if hours else f'{minutes}:{secs:02d}'


def estimate_remaining(done: int, total: int, elapsed: float) -> float:
    """Seconds left at the pace so far (``elapsed`` [s] for ``done`` episodes, parallelism included); NaN before
    the first episode has finished.
    """
    if done <= 0:
        return math.nan
    return elapsed / done * max(total - done, 0)


def format_progress(done: int, total: int, elapsed: float, running: int, width: int = PROGRESS_WIDTH) -> str:
    """One progress line: ``[#####.....]  12/40  30%  elapsed 1:05  ETA 2:32  (2 running)``."""
    share = done / total if total else 1.0
    filled = int(round(share * width))
    return (
        f'[{"#" * filled}{"." * (width - filled)}] {done:>{len(str(total))}}/{total} {100 * share:3.0f}%  '
        f'elapsed {format_duration(elapsed)}  ETA {format_duration(estimate_remaining(done, total, elapsed))}'
        f'  ({running} running)'
    )


class Progress:
    """The progress bar on a stream: redrawn in place on a terminal, one line per finished episode otherwise."""

    def __init__(self, total: int, stream=None, clock: Callable[[], float] = time.monotonic) -> None:
        self.total = total
        self.done = 0
        self.stream = stream if stream is not None else sys.stderr
        self.clock = clock
        self.started = clock()
        self.tty = bool(getattr(self.stream, 'isatty', lambda: False)())

    def line(self, running: int) -> str:
        """The current progress line."""
        return format_progress(self.done, self.total, self.clock() - self.started, running)

    def tick(self, running: int) -> None:
        """Redraw the bar (terminals only)."""
        if self.tty:
            self.stream.write('\r' + self.line(running))
            self.stream.flush()

    def finished(self, row: EpisodeRow, running: int) -> None:
        """Count a finished episode and show it."""
        self.done += 1
        what = f'{row.suite}/{row.scenario} {row.controller}: {row.outcome}'
        if row.outcome != 'error' and math.isfinite(row.time):
            what += f' after {row.time:.1f} s'
        elif row.error:
            what += f' ({row.error[:80]})'
        self.stream.write(('\r\033[K' if self.tty else '') + f'{what}\n')
        if self.tty:
            self.tick(running)
        else:
            self.stream.write(self.line(running) + '\n')
        self.stream.flush()

    def close(self) -> None:
        """End the redrawn line."""
        if self.tty:
            self.stream.write('\n')
            self.stream.flush()


# --- episodes -------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class EpisodeFiles:
    """Where one episode's outputs go, under the output folder."""

    result: Path  # the runner's JSON result
    logs: Path  # runner and node logs
    bag: Path | None  # rosbag2 folder, with --record

    @classmethod
    def of(cls, spec: EpisodeSpec, out: Path, record: bool) -> EpisodeFiles:
        """The files of ``spec`` under ``out``."""
        suite = safe_name(spec.suite)
        slug = safe_name(spec.slug)
        return cls(
            out / 'episodes' / suite / f'{slug}.json',
            out / 'logs' / suite / slug,
            out / 'bags' / suite / slug if record else None,
        )


def episode_timeout(spec: EpisodeSpec) -> float:
    """Wall-clock limit [s] handed to the runner: :data:`EPISODE_TIMEOUT_BASE` plus
    :data:`EPISODE_TIMEOUT_FACTOR` per simulated second of the time limit (the lock-step stack runs faster than
    real time; this only catches a stack that hangs).
    """
    return EPISODE_TIMEOUT_BASE + EPISODE_TIMEOUT_FACTOR * spec.time_limit


def episode_command(spec: EpisodeSpec, files: EpisodeFiles, overrides: tuple[str, ...] = ()) -> list[str]:
    """The ``vphmpc-run`` command line of one episode; ``overrides``: the ``--param``/``--params-file`` arguments
    (:func:`override_arguments`), the same for every episode.
    """
    args = [
        '--scenario',
        spec.scenario_file,
        '--controller',
        spec.controller,
        '--seed',
        str(spec.seed),
        '--out',
        str(files.result),
        '--log-dir',
        str(files.logs),
        '--timeout',
        f'{episode_timeout(spec):g}',
    ]
    if files.bag is not None:
        args += ['--record', str(files.bag)]
    return python_module_command('vphmpc_ros.apps.runner', *args, *overrides)


@dataclass(frozen=True)
class Overrides:
    """The parameter overrides of a bench run (``--param``, ``--params-file``), checked as ``vphmpc-run`` checks them;
    every episode gets them, and the report and ``parameters.json`` record them.
    """

    params: tuple[str, ...] = ()  # NODE:NAME=VALUE
    params_files: tuple[tuple[str, str, str], ...] = ()  # (node, absolute path, sha256 of the content)

    @classmethod
    def of(cls, params: list[str], params_files: list[str]) -> Overrides:
        """Check the items (``ValueError`` naming a bad one) and take each file's path and content hash."""
        try:
            for item in params:
                parse_param(item)
            files = [parse_params_file(item) for item in params_files]
        except RunnerError as exc:
            raise ValueError(str(exc)) from None
        hashed = tuple((node, path, hashlib.sha256(Path(path).read_bytes()).hexdigest()) for node, path in files)
        return cls(tuple(params), hashed)

    def arguments(self) -> tuple[str, ...]:
        """The ``vphmpc-run`` arguments."""
        args: list[str] = []
        for node, path, _ in self.params_files:
            args += ['--params-file', f'{node}={path}']
        for item in self.params:
            args += ['--param', item]
        return tuple(args)

    def describe(self) -> str:
        """One line for the report: every override, or ``none``."""
        items = [f'`{item}`' for item in self.params]
        items += [f'`{node}={path}` (sha256 {digest[:12]})' for node, path, digest in self.params_files]
        return ', '.join(items) or 'none (the config files)'

    def to_json(self) -> dict:
        """What ``parameters.json`` holds."""
        return {
            'params': list(self.params),
            'params_files': [{'node': n, 'path': p, 'sha256': d} for n, p, d in self.params_files],
        }


def check_same_overrides(out: Path, overrides: Overrides, record: bool = True) -> None:
    """Check ``overrides`` are those of the rows already in ``out`` (``ValueError``: rows of two parameter sets in one
    report could not be told apart; use another ``--out``); ``record``: write them to ``out/parameters.json``.
    """
    path = out / PARAMETERS_FILE
    wanted = overrides.to_json()
    if path.exists():
        try:
            recorded = json.loads(path.read_text())
        except ValueError as exc:
            raise ValueError(f'{path}: unreadable: {exc}') from None
        if recorded != wanted:
            raise ValueError(
                f'{out} holds results of other parameter overrides ({path}: {json.dumps(recorded)}; this run: '
                f'{json.dumps(wanted)}): compare two parameter sets in two output folders'
            )
    elif (out / RESULTS_FILE).exists() and (overrides.params or overrides.params_files):
        raise ValueError(
            f'{out} holds results without parameter overrides: compare two parameter sets in two output folders'
        )
    elif record:
        path.write_text(json.dumps(wanted, indent=2) + '\n')


class ConfigurationRejectedError(RuntimeError):
    """A runner said a node rejected its configuration (a --param or --params-file): every episode would."""


def rejected_configuration(row: EpisodeRow) -> bool:
    """Whether ``row`` is the error of a runner whose node rejected its parameters (``vphmpc-run`` says
    ``invalid configuration of NODE: ...``), rather than the failure of one episode.
    """
    return row.outcome == 'error' and 'invalid configuration of ' in row.error


def last_message(log: str) -> str:
    """The last non-empty line of a log (the runner prints its reason last), or a note that it printed nothing."""
    lines = [line.strip() for line in log.splitlines() if line.strip()]
    return lines[-1] if lines else 'no output'


def finished_row(spec: EpisodeSpec, returncode: int, files: EpisodeFiles, log: str, wall_time: float) -> EpisodeRow:
    """The row of an episode whose runner exited with ``returncode``: from its JSON result on exit code 0, else
    an ``error`` row naming the exit code and the runner's last message.
    """
    if returncode == 0:
        try:
            return row_from_result(spec, json.loads(files.result.read_text()))
        except (OSError, ValueError) as exc:
            return error_row(spec, f'runner exited 0 but its result is unreadable: {exc}', wall_time)
    return error_row(spec, f'runner exit code {returncode}: {last_message(log)}', wall_time)


@dataclass
class _Job:
    spec: EpisodeSpec
    files: EpisodeFiles
    process: NodeProcess
    started: float  # [s] monotonic
    deadline: float  # [s] monotonic, when it is killed


CommandBuilder = Callable[[EpisodeSpec, EpisodeFiles], list[str]]


def _start(spec: EpisodeSpec, out: Path, record: bool, command: CommandBuilder) -> _Job:
    files = EpisodeFiles.of(spec, out, record)
    for stale in (files.logs, files.bag):  # left by an interrupted attempt
        if stale is not None and stale.exists():
            shutil.rmtree(stale)
    files.logs.mkdir(parents=True)
    files.result.parent.mkdir(parents=True, exist_ok=True)
    files.result.unlink(missing_ok=True)
    if files.bag is not None:
        files.bag.parent.mkdir(parents=True, exist_ok=True)
    env = {k: v for k, v in os.environ.items() if k != 'ROS_DOMAIN_ID'}  # each runner reserves its own domain
    now = time.monotonic()
    return _Job(
        spec,
        files,
        NodeProcess('runner', command(spec, files), env, files.logs),
        now,
        now + episode_timeout(spec) + KILL_GRACE,
    )


def run_episodes(
    todo: list[EpisodeSpec],
    out: Path,
    jobs: int,
    progress: Progress,
    rows: list[EpisodeRow],
    record: bool = False,
    command: CommandBuilder = episode_command,
) -> None:
    """Run the episodes of ``todo``, ``jobs`` at a time, appending each row to ``out/results.csv`` and to ``rows``
    as it finishes. On ``KeyboardInterrupt`` the running episodes are stopped (SIGINT: the runner stops its nodes)
    and get no row, then the interrupt goes on.
    """
    queue = list(todo)
    running: list[_Job] = []
    try:
        while queue or running:
            while queue and len(running) < jobs:
                running.append(_start(queue.pop(0), out, record, command))
            time.sleep(POLL_PERIOD)
            for job in list(running):
                code = job.process.returncode
                overdue = code is None and time.monotonic() > job.deadline
                if code is None and not overdue:
                    continue
                if overdue:
                    job.process.stop(grace=STOP_GRACE)
                running.remove(job)
                wall = time.monotonic() - job.started
                if code is None:  # overdue
                    row = error_row(job.spec, f'killed after {wall:.0f} s wall clock (runner hung)', wall)
                else:
                    job.process.stop()  # reaps anything left in its process group, closes the log
                    row = finished_row(job.spec, code, job.files, job.process.log(), wall)
                if rejected_configuration(row):
                    for other in running:
                        other.process.stop(grace=STOP_GRACE)
                    running.clear()
                    raise ConfigurationRejectedError(row.error)
                append_row(out / RESULTS_FILE, row)
                rows.append(row)
                progress.finished(row, len(running))
            progress.tick(len(running))
    except KeyboardInterrupt:
        for job in running:
            job.process.stop(grace=STOP_GRACE)
        raise
    finally:
        progress.close()


# --- long-lived stacks ----------------------------------------------------------------------------------------


def worker_command(controller: str, layout: str, log_dir: Path, overrides: tuple[str, ...] = ()) -> list[str]:
    """The command line of one long-lived stack (:mod:`vphmpc_ros.bench.worker`); ``overrides``: the
    ``--param``/``--params-file`` arguments (:meth:`Overrides.arguments`), the same for every episode.
    """
    args = ['--controller', controller, '--layout', layout, '--log-dir', str(log_dir), *overrides]
    return python_module_command('vphmpc_ros.bench.worker', *args)


def episode_request(spec: EpisodeSpec, files: EpisodeFiles) -> str:
    """The line that asks a worker for the episode ``spec`` (see :mod:`vphmpc_ros.bench.worker`)."""
    return json.dumps(
        {
            'scenario': spec.scenario_file,
            'seed': spec.seed,
            'timeout': episode_timeout(spec),
            'out': str(files.result),
            'logs': str(files.logs),
        }
    )


@dataclass
class _Stack:
    controller: str
    process: NodeProcess
    log_dir: Path  # the worker's log and its nodes' logs


@dataclass
class _Slot:
    """One of the ``--jobs`` places an episode runs in: its stack (None until the first, and after a crash) and the
    episode running on it.
    """

    index: int
    stack: _Stack | None = None
    job: _Job | None = None
    stacks_started: int = 0


WorkerBuilder = Callable[[str, Path], list[str]]  # (controller, log folder) -> the worker's command line


def _next_for(slot: _Slot, queue: list[EpisodeSpec]) -> EpisodeSpec:
    """The next episode for ``slot``: the first of its stack's controller, else the first in the queue."""
    if slot.stack is not None:
        for i, spec in enumerate(queue):
            if spec.controller == slot.stack.controller:
                return queue.pop(i)
    return queue.pop(0)


def _start_stack(slot: _Slot, controller: str, out: Path, command: WorkerBuilder) -> _Stack:
    log_dir = out / 'logs' / 'stacks' / f'job{slot.index}_{slot.stacks_started}_{safe_name(controller)}'
    if log_dir.exists():  # left by an earlier run of the bench
        shutil.rmtree(log_dir)
    log_dir.mkdir(parents=True)
    slot.stacks_started += 1
    env = {k: v for k, v in os.environ.items() if k != 'ROS_DOMAIN_ID'}  # each stack reserves its own domain
    process = NodeProcess('worker', command(controller, log_dir), env, log_dir, stdin_pipe=True)
    return _Stack(controller, process, log_dir)


def _stop_stack(slot: _Slot) -> None:
    if slot.stack is not None:
        slot.stack.process.stop(grace=STOP_GRACE)
        slot.stack = None


def _send(slot: _Slot, spec: EpisodeSpec, out: Path, record: bool) -> _Job:
    """Hand ``spec`` to the slot's stack (its files prepared as for a fresh runner)."""
    assert slot.stack is not None
    files = EpisodeFiles.of(spec, out, record)
    if files.logs.exists():
        shutil.rmtree(files.logs)
    files.logs.mkdir(parents=True)
    files.result.parent.mkdir(parents=True, exist_ok=True)
    files.result.unlink(missing_ok=True)
    (files.logs / STACK_LOGS_FILE).write_text(f'{slot.stack.log_dir}\n')
    slot.stack.process.send(episode_request(spec, files))  # a closed stdin: the worker died, seen at the next poll
    now = time.monotonic()
    return _Job(spec, files, slot.stack.process, now, now + episode_timeout(spec) + KILL_GRACE)


def _finished_on_stack(slot: _Slot) -> EpisodeRow | None:
    """The row of the slot's episode when it is over (the stack is stopped when it crashed or hung), else None."""
    job, stack = slot.job, slot.stack
    assert job is not None and stack is not None
    wall = time.monotonic() - job.started
    if job.files.result.exists():
        row = finished_row(job.spec, 0, job.files, '', wall)
        if row.outcome == 'error' or row.error:  # the worker restarts after it (bench/worker.py): none for it now
            _stop_stack(slot)
        return row
    code = stack.process.returncode
    if code is not None:
        row = error_row(job.spec, f'stack exited with code {code}: {last_message(stack.process.log())}', wall)
    elif time.monotonic() > job.deadline:
        row = error_row(job.spec, f'killed after {wall:.0f} s wall clock (stack hung)', wall)
    else:
        return None
    _stop_stack(slot)
    return row


def run_on_stacks(
    todo: list[EpisodeSpec],
    out: Path,
    jobs: int,
    progress: Progress,
    rows: list[EpisodeRow],
    layout: str = BENCH_LAYOUT,
    command: WorkerBuilder | None = None,
    overrides: tuple[str, ...] = (),
) -> None:
    """Run the episodes of ``todo`` on ``jobs`` long-lived stacks (:mod:`vphmpc_ros.bench.worker`), each in its own
    DDS domain and for one controller, appending each row to ``out/results.csv`` and to ``rows`` as it finishes. A
    slot takes the next episode of its stack's controller, else the next one (and a stack of that controller). A
    stack that crashed or hung (the episode's row: ``error``) is replaced by a fresh one for the next episode. On
    ``KeyboardInterrupt`` the stacks are stopped (SIGINT) and the running episodes get no row. A node that rejects
    its configuration (``overrides``) raises :class:`ConfigurationRejectedError`: every episode would fail so.
    """
    build = command or (lambda controller, log_dir: worker_command(controller, layout, log_dir, overrides))
    queue = list(todo)
    slots = [_Slot(i) for i in range(jobs)]
    try:
        while queue or any(slot.job for slot in slots):
            for slot in slots:
                if slot.job is not None or not queue:
                    continue
                spec = _next_for(slot, queue)
                stack = slot.stack
                if stack is not None and (stack.controller != spec.controller or stack.process.returncode is not None):
                    _stop_stack(slot)
                if slot.stack is None:
                    slot.stack = _start_stack(slot, spec.controller, out, build)
                slot.job = _send(slot, spec, out, False)
            time.sleep(POLL_PERIOD_STACKS)
            running = sum(slot.job is not None for slot in slots)
            for slot in slots:
                if slot.job is None:
                    continue
                row = _finished_on_stack(slot)
                if row is None:
                    continue
                slot.job = None
                running -= 1
                if rejected_configuration(row):
                    raise ConfigurationRejectedError(row.error)
                append_row(out / RESULTS_FILE, row)
                rows.append(row)
                progress.finished(row, running)
            progress.tick(running)
    finally:
        for slot in slots:
            _stop_stack(slot)
        progress.close()


# --- the command line ------------------------------------------------------------------------------------------


def parse_controllers(text: str) -> list[str]:
    """``vphmpc,dwa`` -> the list, each known and once; ``ValueError`` naming an unknown one."""
    names = [name.strip() for name in text.split(',') if name.strip()]
    if not names:
        raise ValueError('--controllers: none given')
    unknown = [n for n in names if n not in CONTROLLERS]
    if unknown:
        raise ValueError(f'--controllers: unknown controller {unknown[0]!r} (known: {", ".join(CONTROLLERS)})')
    return list(dict.fromkeys(names))


def build_parser() -> argparse.ArgumentParser:
    """The ``vphmpc-bench`` command line."""
    p = argparse.ArgumentParser(
        prog='vphmpc-bench',
        description=__doc__.split('\n\n')[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split('\n\n', 1)[1],
    )
    p.add_argument(
        '--suite',
        action='append',
        required=True,
        metavar='NAME_OR_DIR',
        help=f'{", ".join(SUITE_NAMES)}, or a folder in BARN (barn_<i>.json) or MRPB (tests.json) format; repeatable',
    )
    p.add_argument(
        '--controllers',
        default=','.join(CONTROLLERS),
        type=parse_controllers,
        help=f'comma-separated, of {", ".join(CONTROLLERS)} (default: all)',
    )
    p.add_argument('--jobs', type=int, default=1, help='episodes in parallel (default 1)')
    p.add_argument('--out', required=True, metavar='DIR', help='output folder; re-use it to resume')
    p.add_argument('--limit', type=int, default=None, metavar='K', help='at most K scenarios per suite')
    p.add_argument('--seed', type=int, default=0, help='seed of the built-in suite and of every episode')
    p.add_argument(
        '--mrpb-global-path',
        type=float,
        default=0.0,
        metavar='M',
        help="MRPB as its protocol intends: follow waypoints every M metres along an A* path on the test's map "
        '(default 0: drive to the goal only)',
    )
    p.add_argument(
        '--record',
        action='store_true',
        help='record a rosbag2 of every episode under DIR/bags (each episode on fresh processes)',
    )
    p.add_argument(
        '--fresh-processes',
        action='store_true',
        help='every episode a vphmpc-run of its own (fresh processes), not on a long-lived stack',
    )
    p.add_argument(
        '--layout',
        default=BENCH_LAYOUT,
        choices=LAYOUTS,
        help=f'the long-lived stacks: every node in one process, or each its own (default {BENCH_LAYOUT})',
    )
    p.add_argument('--retry-errors', action='store_true', help='run again the planned episodes whose rows are errors')
    p.add_argument('--dry-run', action='store_true', help='list the planned episodes and exit')
    p.add_argument(
        '--oracle',
        action=argparse.BooleanOptionalAction,
        default=True,
        help='judge every scenario with the feasibility oracle first (default: on)',
    )
    p.add_argument(
        '--oracle-expansions',
        type=int,
        default=OracleParams.max_expansions,
        metavar='N',
        help=f'search budget per scenario, in expanded nodes (default {OracleParams.max_expansions}); then unknown',
    )
    p.add_argument(
        '--oracle-seconds',
        type=float,
        default=0.0,
        metavar='S',
        help='wall-clock budget per scenario [s], 0 = none (default); results cut by it are not cached',
    )
    p.add_argument(
        '--oracle-margin',
        type=float,
        default=0.0,
        metavar='M',
        help="the oracle's body grown by M [m] on every side (default 0: the true body)",
    )
    p.add_argument('--oracle-cache', default='', metavar='DIR', help='the oracle cache (default: DIR/oracle)')
    p.add_argument('--oracle-only', action='store_true', help='judge the planned scenarios, write oracle.csv, exit')
    p.add_argument(
        '--param',
        action='append',
        default=[],
        metavar='NODE:NAME=VALUE',
        help="a node's parameter for every episode, as vphmpc-run's --param; repeatable; recorded in the report",
    )
    p.add_argument(
        '--params-file',
        action='append',
        default=[],
        metavar='NODE=FILE',
        help="a node's parameter file for every episode, as vphmpc-run's --params-file; repeatable",
    )
    return p


Verdicts = dict[tuple[str, str], tuple[str, float]]  # (suite, scenario) -> (yes | no | unknown, path length [m])


def judge_plan(
    plan: list[EpisodeSpec], params: OracleParams, cache_dir: Path, jobs: int
) -> dict[tuple[str, str], OracleResult]:
    """The oracle's verdict on every planned scenario, (suite, scenario) -> result (progress and failures on
    stderr). A scenario the oracle cannot read gets none (its rows keep an empty ``feasible``).
    """
    files = list(dict.fromkeys(spec.scenario_file for spec in plan))
    counts = {'yes': 0, 'no': 0, 'unknown': 0, 'cached': 0}

    def report(file: str, result: OracleResult | str) -> None:
        if isinstance(result, str):
            print(f'vphmpc-bench: oracle: {file}: {result}', file=sys.stderr)
            return
        counts[result.feasible] += 1
        counts['cached'] += result.cached
        done = counts['yes'] + counts['no'] + counts['unknown']
        if done % 10 == 0 or done == len(files):
            print(
                f'vphmpc-bench: oracle: {done}/{len(files)} scenarios ({counts["cached"]} from the cache): '
                f'{counts["yes"]} feasible, {counts["no"]} infeasible, {counts["unknown"]} unknown',
                file=sys.stderr,
            )

    by_file = judge_files(files, params, str(cache_dir), jobs, report)
    results: dict[tuple[str, str], OracleResult] = {}
    for spec in plan:
        result = by_file.get(spec.scenario_file)
        if isinstance(result, OracleResult):
            results[(spec.suite, spec.scenario)] = result
    return results


def verdicts_of(results: dict[tuple[str, str], OracleResult]) -> Verdicts:
    """(suite, scenario) -> (verdict, path length [m]) of the oracle's results."""
    return {key: (r.feasible, r.path_length) for key, r in results.items()}


def git_commit(repository: Path) -> str:
    """``git rev-parse HEAD`` of ``repository``, noting uncommitted changes; ``unknown`` outside a source checkout
    (an installed package has no commit of its own).
    """
    if not (repository / 'package.xml').is_file():
        return 'unknown'
    try:
        head = subprocess.run(
            ['git', 'rev-parse', 'HEAD'], cwd=repository, capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ['git', 'status', '--porcelain', '--untracked-files=no'],
            cwd=repository,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return 'unknown'
    return f'{head} (with uncommitted changes)' if dirty else head


def write_report(out: Path, info: RunInfo, barn_suites: set[str], verdicts: Verdicts | None = None) -> list[Path]:
    """``summary.md`` and the figures over every row of ``out/results.csv``; with ``verdicts``, rows of an earlier
    run get this run's oracle verdicts first (results.csv is rewritten when that changes one).
    """
    rows = read_rows(out / RESULTS_FILE)
    if verdicts:
        rows, changed = with_oracle(rows, verdicts)
        if changed:
            write_rows(out / RESULTS_FILE, rows)
    summary = out / SUMMARY_FILE
    summary.write_text(summary_markdown(rows, info, barn_suites))
    return [summary, *write_figures(rows, out)] if rows else [summary]


def oracle_spec(spec: EpisodeSpec, verdicts: Verdicts) -> EpisodeSpec:
    """``spec`` carrying its scenario's verdict (unchanged without one)."""
    verdict = verdicts.get((spec.suite, spec.scenario))
    if verdict is None:
        return spec
    return dataclasses.replace(spec, feasible=verdict[0], oracle_path_length=verdict[1])


def _raise_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``vphmpc-bench``."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    checks = (
        ('--jobs', args.jobs, 1),
        ('--limit', args.limit, 1),
        ('--seed', args.seed, 0),
        ('--oracle-expansions', args.oracle_expansions, 1),
        ('--oracle-seconds', args.oracle_seconds, 0.0),
        ('--oracle-margin', args.oracle_margin, 0.0),
    )
    for name, value, low in checks:
        if value is not None and value < low:
            print(f'vphmpc-bench: {name} must be >= {low}, got {value}', file=sys.stderr)
            return 2
    try:
        overrides = Overrides.of(args.param, args.params_file)
    except ValueError as exc:
        print(f'vphmpc-bench: {exc}', file=sys.stderr)
        return 2
    out = Path(args.out).resolve()
    started = time.monotonic()
    try:
        out.mkdir(parents=True, exist_ok=True)
        check_same_overrides(out, overrides, record=not args.dry_run)
        done = read_rows(out / RESULTS_FILE)
        print('vphmpc-bench: loading the suites ...', file=sys.stderr)
        suites = load_suites(args.suite, args.seed, args.limit, args.mrpb_global_path)
        plan = plan_episodes(suites, args.controllers, args.seed, out)
    except (BenchmarkDataError, ResultsFileError, OSError, ValueError) as exc:
        print(f'vphmpc-bench: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('vphmpc-bench: interrupted while loading the suites; nothing was run', file=sys.stderr)
        return 130
    if args.retry_errors:
        planned = {spec.key for spec in plan}
        kept = [r for r in done if not (r.outcome == 'error' and r.key in planned)]
        if len(kept) < len(done):
            write_rows(out / RESULTS_FILE, kept)
            done = kept
    todo = pending(plan, done)
    print(
        f'vphmpc-bench: {len(plan)} episodes planned ({len(plan) // max(len(args.controllers), 1)} scenarios x '
        f'{len(args.controllers)} controllers), {len(plan) - len(todo)} already in {out / RESULTS_FILE}, '
        f'{len(todo)} to run with {args.jobs} jobs',
        file=sys.stderr,
    )
    if args.oracle_only and not args.oracle:
        print('vphmpc-bench: --oracle-only and --no-oracle exclude each other', file=sys.stderr)
        return 2
    if args.dry_run:
        for spec in todo:
            print(f'{spec.suite}\t{spec.family}\t{spec.scenario}\t{spec.controller}\t{spec.scenario_file}')
        return 0
    info = dict(
        command=shlex.join(['vphmpc-bench', *argv]),
        commit=git_commit(Path(__file__).resolve().parents[2]),
        date=datetime.datetime.now().astimezone().isoformat(timespec='seconds'),
        jobs=args.jobs,
        cpus=os.cpu_count() or 1,
        skipped=len(plan) - len(todo),
        scenario_dir=SCENARIO_DIR,
        overrides=overrides.describe(),
    )
    barn_suites = {s.label for s in suites if s.kind == 'barn'}
    previous_term = signal.signal(signal.SIGTERM, _raise_interrupt)
    # a shell starts background jobs with SIGINT ignored, and Python then keeps it ignored: Ctrl-C must always work
    previous_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    new_rows: list[EpisodeRow] = []
    interrupted = False
    verdicts: Verdicts = {}
    try:
        if args.oracle:
            params = OracleParams(
                max_expansions=args.oracle_expansions, max_seconds=args.oracle_seconds, margin=args.oracle_margin
            )
            judged = judge_plan(plan, params, Path(args.oracle_cache or out / 'oracle').resolve(), args.jobs)
            write_oracle_table(out / ORACLE_FILE, judged)
            verdicts = verdicts_of(judged)
            todo = [oracle_spec(spec, verdicts) for spec in todo]
            if args.oracle_only:
                print(f'vphmpc-bench: oracle: {out / ORACLE_FILE}', file=sys.stderr)
                return 0
        command = functools.partial(episode_command, overrides=overrides.arguments())
        if args.fresh_processes or args.record:
            run_episodes(todo, out, args.jobs, Progress(len(todo)), new_rows, args.record, command)
        else:
            run_on_stacks(
                todo, out, args.jobs, Progress(len(todo)), new_rows, args.layout, overrides=overrides.arguments()
            )
    except KeyboardInterrupt:
        interrupted = True
    except ConfigurationRejectedError as exc:
        print(f'vphmpc-bench: {exc}; no episode can run with these parameters, none more is run', file=sys.stderr)
        if not read_rows(out / RESULTS_FILE):  # a fresh folder: the corrected command may use it again
            (out / PARAMETERS_FILE).unlink(missing_ok=True)
        return 2
    finally:
        signal.signal(signal.SIGTERM, previous_term)
        signal.signal(signal.SIGINT, previous_int)
    run_info = RunInfo(**info, wall_time=time.monotonic() - started, ran=len(new_rows))
    files = write_report(out, run_info, barn_suites, verdicts)
    print('vphmpc-bench: report: ' + ', '.join(str(f) for f in files), file=sys.stderr)
    if interrupted:
        print('vphmpc-bench: interrupted; run the same command again to resume', file=sys.stderr)
        return 130
    errors = sum(row.outcome == 'error' for row in new_rows)
    if errors:
        print(
            f'vphmpc-bench: {errors} episodes could not run (outcome error; see results.csv and logs/)', file=sys.stderr
        )
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
