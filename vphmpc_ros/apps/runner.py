"""``vphmpc-run``: one episode of the whole stack, its nodes talking over DDS.

The runner takes the user's ``ROS_DOMAIN_ID`` or else reserves a free one (and prints which), keeps DDS on this
machine (``vphmpc_ros/ros/env.py``), starts ``sim_node``, ``vph_node`` and ``mpc_node`` with the parameter files
from ``config/`` (``--layout``: all three in one process on one executor, the default, or each its own process)
and, on request, ``recorder_node`` (always a process of its own), watches the episode on ``/sim/episode`` and the sim
time on ``/clock``, and stops every process when the episode ends, when a node dies, on a wall-clock
timeout or on Ctrl-C. It writes a JSON result (see :class:`EpisodeResult`). The process handling and the
statistics are plain Python; only :class:`~vphmpc_ros.ros.monitor.EpisodeMonitor` touches rclpy (in its own context).

Exit code 0 when the episode ran, whatever its outcome (``wall_timeout`` included); 2 when it could not run (bad
scenario, an output path that cannot be written, nodes that never came up), with a message naming the cause, before
any process starts when the cause is in the arguments; 128 + the signal (130 for Ctrl-C) when interrupted, after
writing the partial result (outcome ``interrupted``) like a finished one.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import re
import signal
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import yaml

from vphmpc_ros.apps.foxglove_bridge import DEFAULT_PORT, FoxgloveBridge, LiveViewError, port_argument
from vphmpc_ros.core.paths import config_dir
from vphmpc_ros.core.registry import CONTROLLER_NAMES as CONTROLLERS
from vphmpc_ros.core.registry import GUARDED_CONTROLLERS, Family, family_of, vph_variant_of
from vphmpc_ros.core.vehicle import load_vehicle
from vphmpc_ros.ros.env import configure_process_dds, dds_env, domain_for_run, isolated_env
from vphmpc_ros.ros.goals import GOAL_SUBSCRIPTIONS
from vphmpc_ros.ros.monitor import EpisodeMonitor
from vphmpc_ros.ros.node_main import EXIT_BAD_CONFIGURATION
from vphmpc_ros.ros.processes import NodeProcess, python_module_command
from vphmpc_sim.episode import EpisodeStatus
from vphmpc_sim.scenario import ScenarioError, load_scenario, scenario_path

NODE_MODULES = {
    'sim_node': 'vphmpc_sim.sim_node',
    'vph_node': 'vphmpc_ros.nodes.vph_node',
    'mpc_node': 'vphmpc_ros.nodes.mpc_node',
    'recorder_node': 'vphmpc_ros.nodes.recorder_node',
}
TERMINAL_STATES = tuple(s.value for s in EpisodeStatus if s is not EpisodeStatus.RUNNING)  # how an episode ends
#: the runner's own outcomes of an episode it ended: --timeout of wall clock (not the scenario's ``timeout`` of sim
#: time, which is the controller's failure), and a signal (Ctrl-C, SIGTERM)
WALL_TIMEOUT, INTERRUPTED = 'wall_timeout', 'interrupted'
LOCKSTEP_ODOM_WAIT = 1.0  # [s] wall, see node_args
LOCKSTEP_DEADLINE = 30.0  # [s] wall: sim_node's lockstep_timeout in the runner's lock-step runs, see node_args
RATE_LIMIT_TOLERANCE = 1e-3  # [-] relative slack on the steering-rate check (float32 commands)
PROCESS_SETTLE = 0.2  # [s] wall, a process per node: from the controllers' topics seen to sim_node's start
WATCH_PERIOD = 0.02  # [s] wall between two looks of the runner at the episode (the monitor polls, see there)
LAYOUTS = ('one-process', 'processes')  # every node in one process on one executor | each node its own process
# vphmpc-run's default, as the bench's long-lived stacks (vphmpc-bench's BENCH_LAYOUT): one process needs about a
# quarter less CPU per run and was as fast or faster in wall time (README "Process layout and start-up")
RUN_LAYOUT = 'one-process'


class RunnerError(RuntimeError):
    """The episode could not be run (as opposed to an episode that ran and failed)."""


class EpisodeInterrupted(KeyboardInterrupt):
    """A signal ended the episode; ``result`` is what it had done (outcome ``interrupted``), ``signum`` the signal."""

    def __init__(self, result: EpisodeResult, signum: int) -> None:
        super().__init__(f'interrupted by signal {signum}')
        self.result, self.signum = result, signum


@dataclass
class EpisodeConfig:
    """What to run. Paths are absolute after :func:`resolve_config`."""

    scenario: str
    controller: str = 'vphmpc'
    vehicle: str = ''  # empty: the scenario's vehicle
    seed: int = 0
    real_time_factor: float = 0.0  # [-] 0 = lock-step, as fast as possible
    record: str = ''  # rosbag2 output folder; empty: no recording
    storage: str = 'mcap'
    wall_timeout: float = 600.0  # [s] wall clock before the runner gives up
    crash_grace: float = 2.0  # [s] sim time the episode goes on after a node died (watchdog at work)
    kill: dict[str, float] = field(default_factory=dict)  # fault injection: node -> sim time [s] to SIGKILL it
    log_dir: str = ''  # node logs; empty: a temporary folder
    out: str = ''  # the JSON result file (written by main); empty: stdout. Checked with the other paths
    startup_timeout: float = 60.0  # [s] wall clock for every node to come up
    foxglove_port: int | None = None  # serve the live view on 127.0.0.1:PORT (0: a free port); None: no live view
    layout: str = RUN_LAYOUT  # how the nodes run (LAYOUTS); fault injection (kill) needs 'processes'
    # --param: node -> {parameter: value as YAML text}, after the config file and --params-file (ROS: -p wins)
    params: dict[str, dict[str, str]] = field(default_factory=dict)
    params_files: dict[str, list[str]] = field(default_factory=dict)  # --params-file: node -> files, in order

    @property
    def live_view(self) -> bool:
        """Whether the run serves the Foxglove live view (``--foxglove``)."""
        return self.foxglove_port is not None


@dataclass
class SteeringStats:
    """Statistics of the commanded steering, from ``/drive`` in stamp order.

    A control step k is the change Δδ_k = δ_k − δ_(k−1) between two successive commands; it is *forward-tracking*
    when both commands drive forward (speed > 0): steps into, during and out of a stop or a reverse are not. The
    forward metrics compare controllers on what they do while following the heading, without the recovery's moves.
    """

    commands: int = 0
    max_abs_steering_deg: float = 0.0  # [deg]
    max_abs_steering_rate_deg_s: float = 0.0  # [deg/s] |delta_k - delta_(k-1)| / (t_k - t_(k-1))
    rms_delta_steering_deg: float = 0.0  # [deg] RMS of the change per control step
    rate_limit_violations: int = 0  # steps with |d delta / dt| above the vehicle's limit
    steering_travel_deg: float = 0.0  # [deg] total steering travel, sum of |delta_k - delta_(k-1)| over all steps
    forward_steps: int = 0  # forward-tracking steps (both commands with speed > 0)
    rms_delta_steering_forward_deg: float = 0.0  # [deg] RMS of the change over forward-tracking steps (0: none)
    steering_travel_forward_deg: float = 0.0  # [deg] sum of |delta_k - delta_(k-1)| over forward-tracking steps
    reversing_steps: int = 0  # commands with speed < 0 (the recovery's reverse)


@dataclass
class EpisodeResult:
    """The JSON result of one episode."""

    scenario: str
    controller: str
    vehicle: str
    seed: int
    outcome: str  # reached | collision | timeout (the scenario's, sim time) | wall_timeout | interrupted | error
    time: float = math.nan  # [s] sim time at the end
    path_length: float = math.nan  # [m]
    min_clearance: float = math.nan  # [m] smallest distance between the body and an obstacle
    steering: SteeringStats = field(default_factory=SteeringStats)
    latency_ms: dict[str, dict[str, float]] = field(default_factory=dict)  # node -> {p50, p99} [ms]
    scan_to_drive_ms: dict[str, float] = field(default_factory=dict)  # {p50, p99, n} [ms] wall, at sim_node
    missed_deadlines: int = 0
    dead_nodes: list[dict] = field(default_factory=list)  # [{node, exit_code, sim_time}]
    kills: list[dict] = field(default_factory=list)  # --kill: [{node, at, killed, sim_time, reason}] (KillSchedule)
    error: str = ''
    wall_time: float = 0.0  # [s]
    real_time_factor: float = math.nan  # [-] sim time / wall time of the episode
    bag: str = ''
    sim: dict = field(default_factory=dict)  # the simulator's own result file

    def to_json(self) -> str:
        """Pretty JSON, NaN written as null."""
        return json.dumps(_nan_to_none(asdict(self)), indent=2, sort_keys=True)


def _nan_to_none(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _nan_to_none(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_nan_to_none(v) for v in value]
    return value


def steering_statistics(
    stamps: np.ndarray, steering: np.ndarray, max_rate: float, speed: np.ndarray | None = None
) -> SteeringStats:
    """Steering statistics of commands ``steering`` [rad] at ``stamps`` [s] (any order; sorted here), with their
    ``speed`` [m/s] (None: unknown, no forward-tracking step and no reversing count). As for the other fields, a
    metric over no step is 0 (not NaN, so that the statistics of two identical runs compare equal).

    ``max_rate`` [rad/s] is the vehicle's steering-rate limit; a step violates it when
    |Δδ|/Δt > max_rate·(1 + RATE_LIMIT_TOLERANCE). Commands with equal stamps count once (the last). Forward-tracking
    steps: see :class:`SteeringStats`.
    """
    stamps = np.asarray(stamps, dtype=float)
    steering = np.asarray(steering, dtype=float)
    speed = np.full(stamps.shape, math.nan) if speed is None else np.asarray(speed, dtype=float)
    if stamps.size == 0:
        return SteeringStats()
    order = np.argsort(stamps, kind='stable')
    stamps, steering, speed = stamps[order], steering[order], speed[order]
    keep = np.append(np.diff(stamps) > 0.0, True)  # the last of each group of equal stamps
    stamps, steering, speed = stamps[keep], steering[keep], speed[keep]
    stats = SteeringStats(
        commands=int(stamps.size),
        max_abs_steering_deg=float(np.degrees(np.abs(steering).max())),
        reversing_steps=int(np.count_nonzero(speed < 0.0)),
    )
    if stamps.size >= 2:
        d_delta = np.diff(steering)
        rate = np.abs(d_delta) / np.diff(stamps)
        stats.max_abs_steering_rate_deg_s = float(np.degrees(rate.max()))
        stats.rms_delta_steering_deg = float(np.degrees(np.sqrt(np.mean(d_delta**2))))
        stats.rate_limit_violations = int(np.count_nonzero(rate > max_rate * (1.0 + RATE_LIMIT_TOLERANCE)))
        stats.steering_travel_deg = float(np.degrees(np.abs(d_delta).sum()))
        forward = (speed[:-1] > 0.0) & (speed[1:] > 0.0)
        stats.forward_steps = int(np.count_nonzero(forward))
        if stats.forward_steps:
            stats.rms_delta_steering_forward_deg = float(np.degrees(np.sqrt(np.mean(d_delta[forward] ** 2))))
            stats.steering_travel_forward_deg = float(np.degrees(np.abs(d_delta[forward]).sum()))
    return stats


def percentiles_ms(samples_s: list[float]) -> dict[str, float]:
    """p50 and p99 [ms] of durations given in seconds; empty dict without samples."""
    if not samples_s:
        return {}
    values = np.asarray(samples_s, dtype=float) * 1e3
    return {'p50': float(np.percentile(values, 50)), 'p99': float(np.percentile(values, 99)), 'n': int(values.size)}


def scan_subscribers(cfg: EpisodeConfig) -> int:
    """How many ``/scan`` subscribers the simulator waits for before its first scan: vph_node, mpc_node (every mode:
    the scan baselines decide on it, vphmpc checks its predicted path against it), the recorder when recording and
    the live view when served (``foxglove_bridge.GATE_TOPICS``), so that no reader misses the first scans.
    Counting one too few let the first scan go out before vph_node matched: it was lost, the simulator waited a
    whole ``lockstep_timeout`` (a missed deadline) and the run differed from the next one.
    """
    return 2 + bool(cfg.record) + cfg.live_view


def goal_subscribers(cfg: EpisodeConfig) -> int:
    """How many ``/goal_pose`` subscriptions the simulator waits for before its first scan: vph_node's and, in the
    scan baselines (they steer towards the goal), mpc_node's, :data:`~vphmpc_ros.ros.goals.GOAL_SUBSCRIPTIONS` each
    (latched and volatile), the recorder's when recording and the live view's when served. Each topic is matched
    on its own: waiting for the scan's subscribers alone can let the first scans reach vph_node before the latched
    goal.
    """
    return GOAL_SUBSCRIPTIONS * (1 + (family_of(cfg.controller) is Family.SCAN)) + bool(cfg.record) + cfg.live_view


def episode_subscribers(cfg: EpisodeConfig) -> int:
    """How many ``/sim/episode`` subscriptions the simulator waits for before its first scan: vph_node's,
    mpc_node's, the runner's own monitor's (it learns the end of the episode and waits for mpc_node's final report
    by it) and the recorder's when recording. The live view's is not counted: it subscribes only while watched. With
    the monitor unmatched at a short episode's end, the runner learnt of it 1.3-2.6 s late (in 2 of 8
    ``vphmpc-run`` of a BARN world, from the latched sample resent at the match) and stopped the stack that late.
    """
    return 3 + bool(cfg.record)


def node_args(name: str, cfg: EpisodeConfig, sim_result_path: Path) -> list[str]:
    """The ``--ros-args`` of one node: its parameter file from ``config/``, the ``--params-file`` and ``--param``
    overrides, and what the runner sets itself.
    """
    conf = config_dir()
    args = ['--ros-args', '--params-file', str(conf / f'{name.removesuffix("_node")}.yaml')]
    overrides: dict[str, object] = {'use_sim_time': name != 'sim_node'}
    if name == 'sim_node':
        overrides.update(
            scenario=cfg.scenario,
            seed=cfg.seed,
            real_time_factor=float(cfg.real_time_factor),
            result_path=str(sim_result_path),
            startup_timeout=float(cfg.startup_timeout),
            min_scan_subscribers=scan_subscribers(cfg),
            min_goal_subscribers=goal_subscribers(cfg),
            min_episode_subscribers=episode_subscribers(cfg),
        )
        if cfg.vehicle:
            overrides['vehicle'] = cfg.vehicle
    elif name == 'mpc_node':
        overrides.update(controller=cfg.controller, vehicle=cfg.vehicle or scenario_vehicle(cfg.scenario))
    elif name == 'vph_node':
        overrides.update(
            vehicle=cfg.vehicle or scenario_vehicle(cfg.scenario),
            variant=vph_variant_of(cfg.controller),
            guards=cfg.controller in GUARDED_CONTROLLERS,
        )
    elif name == 'recorder_node':
        overrides.update(output=cfg.record, storage=cfg.storage)
    if name in ('vph_node', 'mpc_node') and cfg.real_time_factor == 0.0:
        # lock-step: the odometry of each scan's stamp always comes, and waiting for it costs no sim time; a long
        # wait keeps runs identical even on a loaded machine (the 0.05 s default suits a real robot)
        overrides['odom_wait'] = LOCKSTEP_ODOM_WAIT
    if name == 'sim_node' and cfg.real_time_factor == 0.0 and not cfg.kill:
        # lock-step: a step advanced without its /drive (a missed deadline) changes the run, so the deadline is
        # for a controller that hangs, far beyond any step of a live one. With config/sim.yaml's 1 s, a stack
        # starved for a second on a loaded machine went on without the answer: MRPB maze_2, the first episode
        # of a bench stack while make demo ran, got stuck at 44.9 s where every other run reaches it in 47.5 s.
        # Fault injection keeps the file's deadline: after a kill the simulator must go on without answers.
        overrides['lockstep_timeout'] = LOCKSTEP_DEADLINE
    for file in cfg.params_files.get(name, []):
        args += ['--params-file', file]
    for key, value in overrides.items():
        args += ['-p', f'{key}:={_param_literal(value)}']
    for key, text in cfg.params.get(name, {}).items():  # the user's last: of two -p for one name, the last wins
        args += ['-p', f'{key}:={text}']
    return args


def node_command(name: str, cfg: EpisodeConfig, sim_result_path: Path) -> list[str]:
    """The command line of one node as its own process (the ``processes`` layout): its module and
    :func:`node_args`.
    """
    return python_module_command(NODE_MODULES[name], *node_args(name, cfg, sim_result_path))


def stack_nodes(cfg: EpisodeConfig) -> list[str]:
    """The nodes of the stack of ``cfg``, in start order: the recorder first (it must see everything)."""
    return (['recorder_node'] if cfg.record else []) + ['mpc_node', 'vph_node', 'sim_node']


def stack_command(cfg: EpisodeConfig, sim_result_path: Path) -> list[str]:
    """The command line of the stack in one process (the ``one-process`` layout, :mod:`vphmpc_ros.apps.stack`): every
    node of :func:`stack_nodes` with its :func:`node_args`, but the recorder. The recorder runs in a process of its
    own, as a rosbag2 recorder does: stopped after the others, it takes every message they sent (in their process
    it stopped with them, and the messages of the last step were lost).
    """
    args: list[str] = []
    for name in stack_nodes(cfg):
        if name == 'recorder_node':
            continue
        args += ['--node', name, json.dumps(node_args(name, cfg, sim_result_path))]
    return python_module_command('vphmpc_ros.apps.stack', *args)


#: the parameters vphmpc-run sets from its own options (node -> parameter -> the option): a --param for one of them
#: is refused (the runner relies on them: the controller's family decides which subscribers the simulator awaits)
RUNNER_PARAMETERS = {
    'sim_node': {
        'scenario': '--scenario',
        'seed': '--seed',
        'vehicle': '--vehicle',
        'real_time_factor': '--real-time-factor',
        'result_path': '(the runner)',
        'startup_timeout': '(the runner)',
        'min_scan_subscribers': '(the runner)',
        'min_goal_subscribers': '(the runner)',
        'min_episode_subscribers': '(the runner)',
    },
    'vph_node': {'vehicle': '--vehicle'},
    'mpc_node': {'vehicle': '--vehicle', 'controller': '--controller'},
    'recorder_node': {'output': '--record', 'storage': '--storage'},
}
_PARAM_NAME = re.compile(r'[A-Za-z][A-Za-z0-9_.]*')


def _check_node(option: str, item: str, node: str) -> None:
    if node not in NODE_MODULES:
        raise RunnerError(f'{option} {item!r}: unknown node {node!r} (nodes: {", ".join(NODE_MODULES)})')


def parse_param(item: str) -> tuple[str, str, str]:
    """``NODE:NAME=VALUE`` (``--param``) -> (node, name, value); :class:`RunnerError` naming what is wrong. VALUE is
    YAML, as after ``-p NAME:=`` (``2.0``, ``true``, ``forest``); the node checks it as at start-up.
    """
    node, colon, rest = item.partition(':')
    name, equals, value = rest.partition('=')
    if not (colon and equals) or not value.strip():
        raise RunnerError(f'--param {item!r}: expected NODE:NAME=VALUE (e.g. vph_node:k_previous=0.5)')
    _check_node('--param', item, node)
    if not _PARAM_NAME.fullmatch(name):
        raise RunnerError(f'--param {item!r}: {name!r} is not a parameter name')
    option = RUNNER_PARAMETERS[node].get(name) or ('(the runner)' if name == 'use_sim_time' else None)
    if option is not None:
        raise RunnerError(f'--param {item!r}: vphmpc-run sets {node}:{name} itself, from {option}')
    return node, name, value.strip()


def parse_params_file(item: str) -> tuple[str, str]:
    """``NODE=FILE`` (``--params-file``) -> (node, absolute path); :class:`RunnerError` unless FILE is a ROS 2
    parameter file (YAML) with a section for NODE (``NODE:`` or ``/**:``, with ``ros__parameters``).
    """
    node, equals, file = item.partition('=')
    if not (equals and file):
        raise RunnerError(f'--params-file {item!r}: expected NODE=FILE (e.g. vph_node=my_vph.yaml)')
    _check_node('--params-file', item, node)
    path = Path(file).expanduser().resolve()
    try:
        content = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise RunnerError(f'--params-file {item!r}: cannot read {path}: {exc}') from None
    sections = (
        {key: value for key, value in (content or {}).items() if key in (node, f'/{node}', '/**')}
        if isinstance(content, dict)
        else {}
    )
    parameters = [v.get('ros__parameters') for v in sections.values() if isinstance(v, dict)]
    if not any(isinstance(p, dict) for p in parameters):
        keys = ', '.join(map(str, content)) if isinstance(content, dict) else type(content).__name__
        raise RunnerError(
            f'--params-file {item!r}: {path} has no parameters for {node} (a "{node}:" or "/**:" section with '
            f'"ros__parameters:"; top level: {keys or "empty"})'
        )
    for names in parameters:
        for name in names or {}:
            if name in RUNNER_PARAMETERS[node]:
                print(
                    f'vphmpc-run: warning: --params-file {item}: {node}:{name} is set by vphmpc-run from '
                    f"{RUNNER_PARAMETERS[node][name]}; the file's value is not used",
                    file=sys.stderr,
                )
    return node, str(path)


def overrides_from_args(params: list[str], params_files: list[str]) -> tuple[dict, dict]:
    """The ``--param`` and ``--params-file`` items -> (:attr:`EpisodeConfig.params`,
    :attr:`EpisodeConfig.params_files`); :class:`RunnerError` for a bad one.
    """
    by_node: dict[str, dict[str, str]] = {}
    for item in params:
        node, name, value = parse_param(item)
        by_node.setdefault(node, {})[name] = value
    files: dict[str, list[str]] = {}
    for item in params_files:
        node, path = parse_params_file(item)
        files.setdefault(node, []).append(path)
    return by_node, files


def _param_literal(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return json.dumps(value)  # a YAML string, so that '1' or 'true' stay strings
    return repr(value)


def scenario_vehicle(scenario: str) -> str:
    """The vehicle (name or YAML path) the scenario file names."""
    return load_scenario(scenario, check_vehicle=False).vehicle


def resolve_config(cfg: EpisodeConfig) -> EpisodeConfig:
    """Validate the configuration early, with messages naming the cause; make paths absolute."""
    if cfg.controller not in CONTROLLERS:
        raise RunnerError(f'unknown controller {cfg.controller!r}; choose one of {", ".join(CONTROLLERS)}')
    try:
        path = scenario_path(cfg.scenario)
        load_scenario(path)
    except (ScenarioError, OSError) as exc:
        raise RunnerError(f'scenario: {exc}') from exc
    cfg.scenario = str(Path(path).resolve())
    check_output_paths(cfg)
    for node, at in cfg.kill.items():
        if node not in NODE_MODULES:
            raise RunnerError(f'--kill {node}: not a node of the stack ({", ".join(NODE_MODULES)})')
        if node == 'recorder_node' and not cfg.record:
            raise RunnerError('--kill recorder_node: the recorder runs only with --record')
        if not (math.isfinite(at) and at >= 0.0):
            raise RunnerError(f'--kill {node}@{at}: the sim time must be a finite number of seconds >= 0')
    if not cfg.record and ('recorder_node' in cfg.params or 'recorder_node' in cfg.params_files):
        raise RunnerError('--param/--params-file recorder_node: the recorder runs only with --record')
    if cfg.layout not in LAYOUTS:
        raise RunnerError(f'unknown layout {cfg.layout!r}; choose one of {", ".join(LAYOUTS)}')
    if cfg.kill:
        cfg.layout = 'processes'  # a node to kill must be a process of its own
    return cfg


def _writable_folder(option: str, path: Path, folder: Path) -> None:
    """Raise :class:`RunnerError` naming ``option`` and ``path`` unless ``folder`` is a folder this process may write
    in.
    """
    if not folder.is_dir():
        raise RunnerError(f'{option} {path}: the folder {folder} does not exist')
    if not os.access(folder, os.W_OK | os.X_OK):
        raise RunnerError(f'{option} {path}: the folder {folder} is not writable')


def check_output_paths(cfg: EpisodeConfig) -> None:
    """``--out``, ``--record`` and ``--log-dir`` made absolute and checked before any process starts, so that an
    episode never runs to its end only to fail writing: the result file's folder exists and is writable (and the
    file is not a folder), the bag folder does not exist yet and its parent is writable, the log folder is created
    (with its parents) and writable. :class:`RunnerError` naming the option and the path otherwise.
    """
    if cfg.out:
        out = Path(cfg.out).resolve()
        if out.is_dir():
            raise RunnerError(f'--out {out}: is a folder (give a file name)')
        _writable_folder('--out', out, out.parent)
        cfg.out = str(out)
    if cfg.record:
        record = Path(cfg.record).resolve()
        if record.exists():
            raise RunnerError(f'--record {record}: exists already (rosbag2 writes a new folder)')
        _writable_folder('--record', record, record.parent)
        cfg.record = str(record)
    if cfg.log_dir:
        log_dir = Path(cfg.log_dir).resolve()
        if log_dir.exists() and not log_dir.is_dir():
            raise RunnerError(f'--log-dir {log_dir}: is a file, not a folder')
        try:
            log_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RunnerError(f'--log-dir {log_dir}: cannot create it: {exc.strerror or exc}') from None
        _writable_folder('--log-dir', log_dir, log_dir)
        cfg.log_dir = str(log_dir)


class KillSchedule:
    """``--kill``: SIGKILL each node at its sim time, and say for each whether it was done and, if not, why
    (:attr:`report`, the result's ``kills``). Pure bookkeeping: the caller passes the processes and the sim time.
    """

    def __init__(self, kill: dict[str, float]) -> None:
        self.pending = dict(kill)  # node -> sim time [s]
        self.report: list[dict] = []

    def due(self, procs: dict, sim_time: float) -> None:
        """Kill every pending node whose time has come (``procs``: name -> process with ``returncode`` and
        ``popen``), or record why it cannot be (it had exited already, or the signal failed).
        """
        for name, at in list(self.pending.items()):
            if sim_time < at:
                continue
            del self.pending[name]
            proc = procs.get(name)
            if proc is None:
                self._record(name, at, sim_time, f'{name} was not started')
            elif proc.returncode is not None:
                self._record(name, at, sim_time, f'{name} had exited already (exit code {proc.returncode})')
            else:
                try:
                    proc.popen.send_signal(signal.SIGKILL)
                except OSError as exc:
                    self._record(name, at, sim_time, f'SIGKILL failed: {exc}')
                else:
                    self._record(name, at, sim_time, '', killed=True)

    def finish(self, sim_time: float, why: str) -> None:
        """The episode ended (``why``) at ``sim_time`` [s]: every kill still pending is reported as not done."""
        for name, at in self.pending.items():
            self._record(name, at, sim_time, f'the episode ended ({why}) at sim time {sim_time:.2f} s, before {at} s')
        self.pending.clear()

    def _record(self, name: str, at: float, sim_time: float, reason: str, killed: bool = False) -> None:
        self.report.append({'node': name, 'at': at, 'killed': killed, 'sim_time': sim_time, 'reason': reason})


def run_episode(cfg: EpisodeConfig) -> EpisodeResult:
    """Run one episode on a fresh stack; never leaves a process behind. Raises :class:`RunnerError` when it cannot
    run, :class:`EpisodeInterrupted` after SIGINT or SIGTERM (every node stopped first, the partial result in it).
    """
    cfg = resolve_config(cfg)
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    interrupted: list[int] = []

    def on_signal(signum, _frame) -> None:
        interrupted.append(signum)

    for s in previous:
        signal.signal(s, on_signal)
    try:
        session = StackSession(cfg, interrupted)
        try:
            result = session.run(cfg.scenario, cfg.seed)
        finally:
            session.close()
        session.complete(result)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    if cfg.record:
        (Path(cfg.record) / 'episode.json').write_text(
            json.dumps(
                _nan_to_none(
                    {
                        'scenario': cfg.scenario,
                        'controller': cfg.controller,
                        'seed': cfg.seed,
                        'vehicle': result.vehicle,
                        'result': asdict(result),
                    }
                ),
                indent=2,
            )
        )
    if interrupted:
        if result.outcome != INTERRUPTED:  # during start-up, before the episode was watched
            result.outcome, result.error = INTERRUPTED, f'interrupted by {signal.Signals(interrupted[0]).name}'
        raise EpisodeInterrupted(result, interrupted[0])
    return result


class StackSession:
    """One running stack (its DDS domain, its node processes in ``cfg.layout``, the monitor) and its episodes, one
    after another: the first is the one the nodes start with, each later one is begun on the running stack by
    setting sim_node's ``result_path``, ``seed`` and ``scenario`` parameters at once (or, for the scenario it holds,
    by ``sim/reset``): sim_node begins a new episode, its id one higher on ``/sim/episode`` (see its docstring).
    Its result is the simulator's result file of that episode, which sim_node writes when it ends.

    ``interrupted`` is the runner's list of signals received: a signal ends the episode being watched. A session
    whose episode ended with an error (a node died, a wall-clock timeout) is to be closed: its stack is not trusted.
    """

    def __init__(self, cfg: EpisodeConfig, interrupted: list[int] | None = None) -> None:
        self.cfg = cfg  # resolved (resolve_config)
        self.interrupted = interrupted if interrupted is not None else []
        self.vehicle_spec = cfg.vehicle or scenario_vehicle(cfg.scenario)  # a name or a YAML path
        self.vehicle = load_vehicle(self.vehicle_spec)
        try:
            env = dds_env()
            self.reservation = domain_for_run()  # the user's ROS_DOMAIN_ID, else a free one
        except ValueError as exc:
            raise RunnerError(str(exc)) from None
        self.env = isolated_env(self.reservation.domain_id, env)
        print(f'vphmpc-run: {self.reservation.describe()}', file=sys.stderr, flush=True)
        self.log_dir = Path(cfg.log_dir or tempfile.mkdtemp(prefix='vphmpc_run_'))
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.procs: dict[str, NodeProcess] = {}
        self.monitor: EpisodeMonitor | None = None
        self.bridge: FoxgloveBridge | None = None
        self.episode_id = -1  # sim_node's id of the episode last begun
        self.result_path = self.log_dir / 'sim_result.json'
        self.scenario = ''  # the scenario sim_node holds
        self.started = time.monotonic()

    def _start(self, scenario: str, seed: int, result_path: Path) -> None:
        """Start the nodes on the first episode, then the monitor (rclpy loads in this process while the nodes load
        theirs; the monitor takes the episode from the latched ``/sim/episode`` whenever it joins). One process:
        all nodes at once, one DDS participant. A process per node: the controllers first, sim_node once their
        topics are seen and 0.2 s more, as before the one-process layout: started together with them, sim_node's
        first scans could go out before the controllers' readers had matched its writer, and under load the
        episode missed lock-step deadlines (and differed from the same episode on one process).
        """
        if self.cfg.foxglove_port is not None:  # before any node: a port that is taken stops the run here
            configure_process_dds()
            self.bridge = _start_live_view(self.cfg.foxglove_port, self.reservation.domain_id)
        first = dataclasses.replace(self.cfg, scenario=scenario, seed=seed)
        one_process = self.cfg.layout == 'one-process'
        if one_process:
            if first.record:  # its own process in either layout (stack_command), started first: it sees everything
                recorder = node_command('recorder_node', first, result_path)
                self.procs['recorder_node'] = NodeProcess('recorder_node', recorder, self.env, self.log_dir)
            self.procs['stack'] = NodeProcess('stack', stack_command(first, result_path), self.env, self.log_dir)
        else:
            for name in stack_nodes(first)[:-1]:  # sim_node is last
                self.procs[name] = NodeProcess(name, node_command(name, first, result_path), self.env, self.log_dir)
        configure_process_dds()  # the monitor's own participant: same transports as the nodes
        self.monitor = EpisodeMonitor(self.reservation.domain_id)
        _wait_for_publishers(self.monitor, self.procs, self.cfg, ['/drive', '/vph/status'], self.interrupted)
        if not one_process and not self.interrupted:
            self.monitor.spin_for(PROCESS_SETTLE)
            sim = NodeProcess('sim_node', node_command('sim_node', first, result_path), self.env, self.log_dir)
            self.procs['sim_node'] = sim

    @property
    def sim_process(self) -> NodeProcess:
        """The process that holds sim_node."""
        return self.procs.get('sim_node') or self.procs['stack']

    def alive(self) -> bool:
        """Whether every process of the stack runs (False before the first episode)."""
        return bool(self.procs) and all(p.returncode is None for p in self.procs.values())

    def run(self, scenario: str, seed: int, result_path: Path | None = None, wall_timeout: float | None = None):
        """Run one episode of ``scenario`` (an absolute path) with laser seed ``seed`` on this stack, its simulator
        result written to ``result_path`` (default: ``sim_result.json`` in the log folder), and return its
        :class:`EpisodeResult` (the simulator's result merged when the episode came to an end; else call
        :meth:`complete` after :meth:`close`). Raises :class:`RunnerError` when the stack cannot start or the
        simulator rejects the episode.
        """
        self.result_path = Path(result_path) if result_path is not None else self.log_dir / 'sim_result.json'
        self.result_path.unlink(missing_ok=True)
        timeout = self.cfg.wall_timeout if wall_timeout is None else wall_timeout
        result = EpisodeResult(
            scenario=scenario,
            controller=self.cfg.controller,
            vehicle=self.vehicle.name,
            seed=seed,
            outcome='error',
            bag=self.cfg.record,
        )
        self.started = time.monotonic()
        if self.monitor is None:
            self._start(scenario, seed, self.result_path)
        else:
            self._begin(scenario, seed)
        self.episode_id += 1
        self.scenario = scenario
        monitor = self.monitor
        assert monitor is not None
        monitor.latency_samples.clear()
        monitor.latency_percentiles.clear()
        monitor.latency_episode.clear()
        kills = KillSchedule(self.cfg.kill)
        if not self.interrupted:  # a signal during the start: no episode to watch
            _watch(
                self.cfg, monitor, self.procs, result, self.interrupted, self.started, timeout, kills, self.episode_id
            )
        why = result.error or ('interrupted' if self.interrupted else f'episode {result.outcome}')
        kills.finish(monitor.sim_time, why)
        result.kills = kills.report
        if result.outcome in TERMINAL_STATES and self._wait_for_result_file():
            self._wait_for_final_report()
            self.complete(result)
        return result

    def _wait_for_final_report(self, nodes: tuple[str, ...] = ('vph_node', 'mpc_node'), timeout: float = 2.0) -> None:
        """Spin until each of ``nodes`` has reported its compute-time percentiles of the episode after its end
        (both do so when sim/episode says it ended), at most ``timeout`` [s] wall: on a long-lived stack no shutdown
        report follows, and an episode can end before the first periodic one. A node whose process has exited (a
        ``--kill``) is not waited for.
        """
        assert self.monitor is not None
        nodes = tuple(n for n in nodes if n not in self.procs or self.procs[n].returncode is None)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            reports = [self.monitor.latency_episode.get(node, ('', '')) for node in nodes]
            if all(episode == str(self.episode_id) and state in TERMINAL_STATES for episode, state in reports):
                return
            self.monitor.spin_for(0.002)

    def _begin(self, scenario: str, seed: int) -> None:
        """A new episode on the running stack (class docstring)."""
        values: dict[str, object] = {'result_path': str(self.result_path), 'seed': int(seed)}
        if scenario != self.scenario:
            values['scenario'] = scenario
        assert self.monitor is not None
        try:
            answer = self.monitor.set_parameters('sim_node', values, self.cfg.startup_timeout, self.alive)
            if not answer.successful:
                raise RunnerError(f'sim_node rejected the episode: {answer.reason}')
            if scenario == self.scenario:
                reset = self.monitor.trigger('/sim/reset', self.cfg.startup_timeout, self.alive)
                if not reset.success:
                    raise RunnerError(f'sim/reset failed: {reset.message}')
        except TimeoutError as exc:
            raise RunnerError(str(exc)) from None

    def _wait_for_result_file(self, timeout: float = 5.0) -> bool:
        """Wait until sim_node has written this episode's ended result (it writes it just after the episode's last
        message); False after ``timeout`` [s] wall or when its process ended.
        """
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                sim = json.loads(self.result_path.read_text())
            except (OSError, ValueError):
                sim = {}
            if sim.get('episode') == self.episode_id and sim.get('outcome') in TERMINAL_STATES:
                return True
            if self.sim_process.returncode is not None:
                return False
            time.sleep(0.002)
        return False

    def complete(self, result: EpisodeResult) -> None:
        """Merge the simulator's result file and the latencies into ``result``, with the wall time from the start
        of the episode (of the stack, for the first) to now.
        """
        result.wall_time = time.monotonic() - self.started
        if self.monitor is not None:
            result.latency_ms = {n: percentiles_ms(s) for n, s in self.monitor.latency_samples.items()}
            result.latency_ms.update(self.monitor.latency_percentiles)
        _merge_sim_result(result, self.result_path, self.vehicle.max_steering_rate)

    def close(self) -> None:
        """Stop every process (the simulator first, the recorder last: it sees all), the monitor and the domain."""
        order = ['stack', 'sim_node', 'vph_node', 'mpc_node', 'recorder_node']
        for name in order:
            if name in self.procs:
                self.procs[name].stop(grace=10.0)
        if self.monitor is not None:
            self.monitor.spin_for(0.0)  # the last diagnostics
            self.monitor.close()
        if self.bridge is not None:
            self.bridge.close()
        self.reservation.release()


def _start_live_view(port: int, domain_id: int) -> FoxgloveBridge:
    """The Foxglove live view on 127.0.0.1:``port`` (:mod:`vphmpc_ros.apps.foxglove_bridge`), started."""
    try:
        bridge = FoxgloveBridge(domain_id, port)
    except LiveViewError as exc:
        raise RunnerError(str(exc)) from exc
    print(f'vphmpc-run: Foxglove live view on {bridge.url}', file=sys.stderr, flush=True)
    return bridge.start()


def _wait_for_publishers(
    monitor: EpisodeMonitor,
    procs: dict[str, NodeProcess],
    cfg: EpisodeConfig,
    topics: list[str],
    interrupted: list[int],
) -> None:
    """Spin until every topic has a publisher or a signal came (``interrupted``); raise :class:`RunnerError` when a
    node dies or time runs out. No settling wait after: the monitor takes the episode from the latched
    ``/sim/episode`` and needs no command.
    """
    deadline = time.monotonic() + cfg.startup_timeout
    while not interrupted and not all(monitor.node.count_publishers(t) > 0 for t in topics):
        for name, proc in procs.items():
            _raise_if_misconfigured(name, proc)
            if proc.returncode is not None:
                raise RunnerError(
                    f'{name} exited with code {proc.returncode} during start-up; its log: '
                    f'{proc.log_path}\n{proc.log()[-2000:]}'
                )
        if time.monotonic() > deadline:
            raise RunnerError(
                f'nodes did not come up within {cfg.startup_timeout:.0f} s (logs in '
                f'{procs[next(iter(procs))].log_path.parent})'
            )
        monitor.spin_for(WATCH_PERIOD)


def _raise_if_misconfigured(name: str, proc: NodeProcess) -> None:
    """:class:`RunnerError` ``invalid configuration of NODE: ...`` when ``proc`` exited with the nodes' code for a
    configuration that does not validate (a --param, a --params-file), with the node's own message.
    """
    if proc.returncode != EXIT_BAD_CONFIGURATION:
        return
    log = proc.log()
    found = re.findall(r'invalid configuration: (.*)', log)
    reason = found[-1].strip() if found else f'exit code {proc.returncode}\n{log[-2000:]}'
    if name == 'stack' and found:  # one process: the stack names the node (vphmpc_ros.apps.stack)
        node, _, rest = reason.partition(': ')
        if node in NODE_MODULES:
            name, reason = node, rest
    raise RunnerError(f'invalid configuration of {name}: {reason} (its log: {proc.log_path})')


def _watch(
    cfg: EpisodeConfig,
    monitor: EpisodeMonitor,
    procs: dict[str, NodeProcess],
    result: EpisodeResult,
    interrupted: list[int],
    wall_start: float,
    wall_timeout: float,
    kills: KillSchedule,
    episode_id: int = 0,
) -> None:
    """Wait for episode ``episode_id`` to end, a node to die (then ``crash_grace`` more sim seconds), a timeout
    (``wall_timeout`` [s] from ``wall_start``) or a signal; carry out the ``kills`` on the way. Messages of an
    earlier episode (the latched ``/sim/episode`` of the last one, its clock) do not count.
    """
    crash_time: float | None = None  # [s] sim time of the first node death seen (set with result.dead_nodes)
    sim_process = procs.get('sim_node') or procs['stack']
    while not interrupted:
        monitor.spin_for(WATCH_PERIOD)
        current = monitor.episode.get('episode') == str(episode_id)
        state = monitor.episode.get('state', '') if current else ''
        sim_time = monitor.sim_time if current else 0.0  # [s]
        if state in TERMINAL_STATES:
            result.outcome = state
            for key in ('time', 'path_length', 'min_clearance'):
                if key in monitor.episode:
                    setattr(result, key, float(monitor.episode[key]))
            return
        for name, proc in procs.items():
            _raise_if_misconfigured(name, proc)  # the simulator starts last: its parameters are checked here
            if proc.returncode is not None and not any(d['node'] == name for d in result.dead_nodes):
                result.dead_nodes.append({'node': name, 'exit_code': proc.returncode, 'sim_time': sim_time})
                crash_time = sim_time if crash_time is None else crash_time
        if current:
            kills.due(procs, sim_time)
        if crash_time is not None and (  # a node died
            sim_process.returncode is not None
            or sim_time >= crash_time + cfg.crash_grace
            or time.monotonic() - wall_start > wall_timeout
        ):
            died = ', '.join(f'{d["node"]} (exit code {d["exit_code"]})' for d in result.dead_nodes)
            result.error = f'node died: {died}'
            return
        if time.monotonic() - wall_start > wall_timeout:
            result.outcome = WALL_TIMEOUT
            result.error = f'wall-clock timeout after {wall_timeout:.0f} s (--timeout)'
            return
    result.outcome = INTERRUPTED
    result.error = f'interrupted by {signal.Signals(interrupted[0]).name}'


def _merge_sim_result(result: EpisodeResult, path: Path, max_steering_rate: float) -> None:
    """Take time, path length, clearance, deadlines, the scan-to-drive latency and the steering statistics (of the
    commands the simulator acted on; ``max_steering_rate`` [rad/s]) from the simulator's result file.
    """
    try:
        sim = json.loads(path.read_text())
    except (OSError, ValueError):
        return
    result.sim = sim
    for key in ('time', 'path_length', 'min_clearance', 'missed_deadlines'):
        if sim.get(key) is not None:
            setattr(result, key, type(getattr(result, key))(sim[key]))
    result.scan_to_drive_ms = sim.get('scan_to_drive_ms') or {}
    commands = np.array(sim.get('commands', {}).get('rows') or np.empty((0, 3)), dtype=float).reshape(-1, 3)
    result.steering = steering_statistics(commands[:, 0], commands[:, 1], max_steering_rate, commands[:, 2])
    if result.outcome == 'error' and not result.error and sim.get('outcome') in TERMINAL_STATES:
        result.outcome = sim['outcome']
    if result.wall_time > 0 and math.isfinite(result.time):
        result.real_time_factor = result.time / result.wall_time


def build_parser() -> argparse.ArgumentParser:
    """The ``vphmpc-run`` command line."""
    p = argparse.ArgumentParser(prog='vphmpc-run', description=__doc__.split('\n\n')[0])
    p.add_argument('--scenario', required=True, help='scenario name in config/scenarios or a YAML path')
    p.add_argument('--controller', default='vphmpc', choices=CONTROLLERS)
    p.add_argument('--vehicle', default='', help="vehicle name or YAML (default: the scenario's)")
    p.add_argument('--record', default='', metavar='DIR', help='write a rosbag2 to this new folder')
    p.add_argument('--storage', default='mcap', choices=('mcap', 'sqlite3'))
    p.add_argument('--out', default='', metavar='FILE', help='write the JSON result here (default: stdout)')
    p.add_argument('--real-time-factor', type=float, default=0.0, help='0 = lock-step, as fast as possible')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--timeout', type=float, default=600.0, help='wall-clock limit [s]')
    p.add_argument('--log-dir', default='', help='folder for the node logs (default: a temporary one)')
    p.add_argument(
        '--layout',
        default=RUN_LAYOUT,
        choices=LAYOUTS,
        help=f'every node in one process on one executor, or each node its own process (default {RUN_LAYOUT}; '
        '--kill: always the latter)',
    )
    p.add_argument(
        '--kill',
        action='append',
        default=[],
        metavar='NODE@T',
        help='fault injection: SIGKILL NODE at sim time T [s] (e.g. vph_node@5)',
    )
    p.add_argument(
        '--param',
        action='append',
        default=[],
        metavar='NODE:NAME=VALUE',
        help='set a parameter of a node (vph_node, mpc_node, sim_node, recorder_node), after its config file; '
        'VALUE as in -p NAME:=VALUE; repeatable; the node checks it (a bad one: exit 2 naming it)',
    )
    p.add_argument(
        '--params-file',
        action='append',
        default=[],
        metavar='NODE=FILE',
        help='a ROS 2 parameter file for a node, after its config file (--param still wins); repeatable',
    )
    p.add_argument(
        '--foxglove',
        nargs='?',
        const=DEFAULT_PORT,
        type=port_argument,
        metavar='PORT',
        help=f'serve the run live over the Foxglove WebSocket protocol on 127.0.0.1:PORT (default {DEFAULT_PORT})',
    )
    return p


def config_from_args(args: argparse.Namespace) -> EpisodeConfig:
    """Command-line arguments -> :class:`EpisodeConfig`."""
    kill: dict[str, float] = {}
    for item in args.kill:
        node, _, at = item.partition('@')
        if node in kill:
            raise RunnerError(f'--kill {node}: given twice')
        try:
            kill[node] = float(at)
        except ValueError:
            raise RunnerError(f'--kill {item!r}: expected NODE@SECONDS') from None
    params, params_files = overrides_from_args(args.param, args.params_file)
    return EpisodeConfig(
        scenario=args.scenario,
        controller=args.controller,
        vehicle=args.vehicle,
        seed=args.seed,
        real_time_factor=args.real_time_factor,
        record=args.record,
        storage=args.storage,
        wall_timeout=args.timeout,
        kill=kill,
        log_dir=args.log_dir,
        out=args.out,
        foxglove_port=args.foxglove,
        layout=args.layout,
        params=params,
        params_files=params_files,
    )


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``vphmpc-run``."""
    args = build_parser().parse_args(argv)
    code = 0
    try:
        cfg = config_from_args(args)
        result = run_episode(cfg)
    except RunnerError as exc:
        print(f'vphmpc-run: {exc}', file=sys.stderr)
        return 2
    except EpisodeInterrupted as exc:
        print('vphmpc-run: interrupted; every node was stopped', file=sys.stderr)
        result, code = exc.result, 128 + exc.signum
    text = result.to_json()
    if cfg.out:  # checked before the episode (check_output_paths)
        Path(cfg.out).write_text(text + '\n')
    else:
        print(text)
    summary = f'{result.outcome} after {result.time:.2f} s sim, path {result.path_length:.2f} m'
    if result.error:
        summary += f' ({result.error})'
    for kill in result.kills:
        if not kill['killed']:
            print(f'vphmpc-run: --kill {kill["node"]}@{kill["at"]:g} not done: {kill["reason"]}', file=sys.stderr)
    print(f'vphmpc-run: {summary}', file=sys.stderr)
    return code


if __name__ == '__main__':
    sys.exit(main())
