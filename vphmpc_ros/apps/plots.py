"""``vphmpc-plot BAG [BAG ...] --out DIR``: the paper's Figs. 7-9 from recorded bags, one curve per bag.

- Fig. 7, ``fig7_trajectories.png``: the path of ``base_link`` from ``/odom`` over the scenario's obstacles (boxes,
  walls, cylinders) and map, start and goal (with its tolerance) marked, equal aspect.
- Fig. 8, ``fig8_steering.png``: the commanded steering angle δ of ``/drive`` [deg] over time [s], with the
  vehicle's ±δ_max; the intervals in which a run reverses (commanded speed < 0: the recovery of ``vphmpc``) are
  shaded in its colour, so that the recovery's steering is not read as the tracking's.
- Fig. 9, ``fig9_steering_change.png``: the change of the control action per control step, Δδ_k = δ_k − δ_(k−1)
  [deg], with ±δ̇_max·Δt, the most one step may change under the steering-rate limit.

Time is the messages' header stamp (sim time; a ``/drive`` carries the stamp of the scan it answers), or the bag's
receive time for messages stamped 0. A control step is one ``/drive`` stamp: commands are sorted by stamp and, of
equal stamps, the last counts (the rule of the runner's steering statistics). Curves are labelled with the
controller from ``BAG/episode.json`` (written by the episode runner), else with the bag folder's name; obstacles
come from the scenario named there or given with ``--scenario``. Pure: rosbags and matplotlib (Agg), no rclpy.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon
from matplotlib.transforms import Affine2D

from vphmpc_ros.core.vehicle import VehicleConfigError, VehicleParams, load_vehicle
from vphmpc_ros.recording.bag_io import BagError, EpisodeInfo, read_episode_info, read_messages, stamp_seconds
from vphmpc_sim.scenario import Scenario, ScenarioError, load_scenario

FIGURE_FILES = ('fig7_trajectories.png', 'fig8_steering.png', 'fig9_steering_change.png')
DPI = 150
MARGIN = 1.0  # [m] around everything drawn in Fig. 7


@dataclass(frozen=True)
class Trajectory:
    """Positions of ``base_link`` in ``odom`` from ``/odom``, in time order."""

    t: np.ndarray  # (N,) [s]
    x: np.ndarray  # (N,) [m]
    y: np.ndarray  # (N,) [m]


@dataclass(frozen=True)
class SteeringSeries:
    """Commanded steering angles from ``/drive``, one per control step, stamps strictly increasing."""

    t: np.ndarray  # (N,) [s]
    delta: np.ndarray  # (N,) [rad]
    speed: np.ndarray | None = None  # (N,) [m/s] commanded speed; None: unknown


@dataclass(frozen=True)
class RunData:
    """What the figures need from one bag."""

    bag: Path
    trajectory: Trajectory
    steering: SteeringSeries
    goals: tuple[tuple[float, float], ...]  # distinct successive /goal_pose positions [m]
    info: EpisodeInfo | None


def message_times(stamps: np.ndarray, receive_ns: np.ndarray) -> np.ndarray:
    """Header stamps [s], or the bag's receive times [ns -> s] when no message carries a stamp (all 0)."""
    stamps = np.asarray(stamps, dtype=float)
    if stamps.size and not np.any(stamps):
        return np.asarray(receive_ns, dtype=float) * 1e-9
    return stamps


def steering_series(stamps: np.ndarray, delta: np.ndarray, speed: np.ndarray | None = None) -> SteeringSeries:
    """Commands (stamps [s], δ [rad], optionally their speed [m/s]) in any order -> one per control step: sorted by
    stamp, the last of equal stamps kept.
    """
    stamps, delta = np.asarray(stamps, dtype=float), np.asarray(delta, dtype=float)
    order = np.argsort(stamps, kind='stable')
    stamps, delta = stamps[order], delta[order]
    keep = np.append(np.diff(stamps) > 0.0, True) if stamps.size else np.zeros(0, dtype=bool)
    kept_speed = None if speed is None else np.asarray(speed, dtype=float)[order][keep]
    return SteeringSeries(t=stamps[keep], delta=delta[keep], speed=kept_speed)


def reversing_intervals(series: SteeringSeries) -> list[tuple[float, float]]:
    """The intervals [t_start, t_end] [s] in which the commands reverse (speed < 0): from the stamp of the first
    reversing command of a run of them to the stamp of the next command (the last stamp when none follows).
    None without speeds.
    """
    if series.speed is None or not series.t.size:
        return []
    reversing = series.speed < 0.0
    edges = np.diff(np.concatenate(([0], reversing.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)  # ends: index after the run
    last = series.t.size - 1
    return [(float(series.t[a]), float(series.t[min(b, last)])) for a, b in zip(starts, ends)]


def steering_changes(series: SteeringSeries) -> tuple[np.ndarray, np.ndarray]:
    """Change of the control action per step: (t_k [s], Δδ_k = δ_k − δ_(k−1) [rad]) for k = 1..N−1."""
    return series.t[1:], np.diff(series.delta)


def read_run(bag: Path | str) -> RunData:
    """Read ``/odom``, ``/drive`` and ``/goal_pose`` of one bag (either storage) and its ``episode.json``."""
    bag = Path(bag)
    odom: list[tuple[float, int, float, float]] = []
    drive: list[tuple[float, int, float, float]] = []
    goals: list[tuple[float, float]] = []
    for m in read_messages(bag, ('/odom', '/drive', '/goal_pose')):
        if m.topic == '/odom':
            p = m.msg.pose.pose.position
            odom.append((stamp_seconds(m.msg.header.stamp), m.timestamp, p.x, p.y))
        elif m.topic == '/drive':
            drive.append(
                (stamp_seconds(m.msg.header.stamp), m.timestamp, m.msg.drive.steering_angle, m.msg.drive.speed)
            )
        elif not goals or goals[-1] != (m.msg.pose.position.x, m.msg.pose.position.y):
            goals.append((m.msg.pose.position.x, m.msg.pose.position.y))
    o = np.array(odom, dtype=float).reshape(-1, 4)
    t_odom = message_times(o[:, 0], o[:, 1])
    order = np.argsort(t_odom, kind='stable')
    d = np.array(drive, dtype=float).reshape(-1, 4)
    return RunData(
        bag=bag,
        trajectory=Trajectory(t=t_odom[order], x=o[order, 2], y=o[order, 3]),
        steering=steering_series(message_times(d[:, 0], d[:, 1]), d[:, 2], d[:, 3]),
        goals=tuple(goals),
        info=read_episode_info(bag),
    )


def run_labels(runs: Sequence[RunData]) -> list[str]:
    """Legend labels: the controller (else the bag folder's name), the bag name where two would be equal, and
    the outcome and time from the runner's result when known.
    """
    names = [r.info.controller if r.info and r.info.controller else r.bag.name for r in runs]
    labels = []
    for run, name in zip(runs, names):
        label = f'{name} [{run.bag.name}]' if names.count(name) > 1 and name != run.bag.name else name
        result = run.info.result if run.info else {}
        outcome, t_end = result.get('outcome'), result.get('time')
        if outcome:
            timing = f', {t_end:.1f} s' if isinstance(t_end, (int, float)) and math.isfinite(t_end) else ''
            label += f' ({outcome}{timing})'
        labels.append(label)
    return labels


@dataclass(frozen=True)
class Scene:
    """What Fig. 7 draws besides the trajectories, and the limits Figs. 8-9 mark."""

    scenario: Scenario | None
    vehicle: VehicleParams | None


def _warn(text: str) -> None:
    print(f'vphmpc-plot: warning: {text}', file=sys.stderr)


def load_scene(runs: Sequence[RunData], scenario: Path | str | None = None) -> Scene:
    """The scenario (``scenario``, else the first run's ``episode.json``) and vehicle of the runs; parts that
    cannot be loaded are left out with a warning, never an error: the figures are still worth having.
    """
    named = [r.info.scenario for r in runs if r.info and r.info.scenario]
    if scenario is None and named:
        scenario = named[0]
        if any(Path(s) != Path(scenario) for s in named):
            _warn(f'the bags come from different scenarios; drawing {scenario}')
    loaded = None
    if scenario is not None:
        try:
            loaded = load_scenario(scenario, check_vehicle=False)
        except (ScenarioError, OSError) as exc:
            _warn(f'obstacles not drawn: {exc}')
    vehicle_name = next((r.info.vehicle for r in runs if r.info and r.info.vehicle), None)
    vehicle_name = vehicle_name or (loaded.vehicle if loaded else None)
    vehicle = None
    if vehicle_name:
        try:
            vehicle = load_vehicle(vehicle_name)
        except VehicleConfigError as exc:
            _warn(f'steering limits not drawn: {exc}')
    return Scene(scenario=loaded, vehicle=vehicle)


def _new_figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), layout='constrained')
    FigureCanvasAgg(fig)
    return fig


def _draw_world(ax, scenario: Scenario) -> list[np.ndarray]:
    """Obstacles and map of ``scenario`` on ``ax``; returns point sets that bound them [m]."""
    bounds = []
    world = scenario.world
    style = {'facecolor': '0.6', 'edgecolor': '0.25', 'linewidth': 0.6, 'zorder': 2}
    for i, box in enumerate(world.boxes):
        corners = box.corners()
        ax.add_patch(Polygon(corners, closed=True, label='obstacles' if i == 0 else None, **style))
        bounds.append(corners)
    for i, c in enumerate(world.cylinders):
        ax.add_patch(Circle((c.x, c.y), c.radius, label='obstacles' if i == 0 and not world.boxes else None, **style))
        bounds.append(np.array([[c.x - c.radius, c.y - c.radius], [c.x + c.radius, c.y + c.radius]]))
    grid = world.grid
    if grid is not None:
        h, w = grid.blocked.shape
        o = grid.origin
        to_world = Affine2D().rotate(o.yaw).translate(o.x, o.y)
        ax.imshow(
            np.ma.masked_where(~grid.blocked, grid.blocked.astype(float)),
            cmap='Greys',
            vmin=0.0,
            vmax=1.4,
            origin='lower',
            extent=(0.0, w * grid.resolution, 0.0, h * grid.resolution),
            interpolation='nearest',
            transform=to_world + ax.transData,
            zorder=1,
        )
        ax.plot([], [], 's', color='0.3', label='map: occupied or unknown')
        bounds.append(
            to_world.transform(
                [
                    [0.0, 0.0],
                    [w * grid.resolution, 0.0],
                    [0.0, h * grid.resolution],
                    [w * grid.resolution, h * grid.resolution],
                ]
            )
        )
    return bounds


def trajectory_figure(runs: Sequence[RunData], labels: Sequence[str], scene: Scene) -> Figure:
    """Fig. 7: trajectories over the obstacles, start and goal marked, equal aspect."""
    scenario = scene.scenario
    bounds: list[np.ndarray] = []
    fig = _new_figure(10.0, 6.0)
    ax = fig.add_subplot()
    start: tuple[float, float, float | None] | None  # (x [m], y [m], yaw [rad] or None: unknown)
    goals: list[tuple[float, float, float | None]]  # (x [m], y [m], tolerance [m] or None: unknown)
    if scenario is not None:
        bounds += _draw_world(ax, scenario)
        start = (scenario.start.x, scenario.start.y, scenario.start.yaw)
        goals = [(w.x, w.y, w.tolerance) for w in scenario.waypoints]
    else:  # no scenario: the first recorded pose and the goals the bag saw
        first = next((r.trajectory for r in runs if r.trajectory.x.size), None)
        start = (first.x[0], first.y[0], None) if first is not None else None
        goals = [(x, y, None) for x, y in next((r.goals for r in runs if r.goals), ())]
    for i, (run, label) in enumerate(zip(runs, labels)):
        traj = run.trajectory
        if not traj.x.size:
            _warn(f'{run.bag}: no /odom messages, no trajectory')
            continue
        color = f'C{i}'
        ax.plot(traj.x, traj.y, color=color, linewidth=1.8, label=label, zorder=4)
        crashed = (run.info.result.get('outcome') if run.info else None) == 'collision'
        ax.plot(
            traj.x[-1],
            traj.y[-1],
            'X' if crashed else 'o',
            color=color,
            markersize=10 if crashed else 5,
            markeredgecolor='k',
            zorder=5,
        )
        bounds.append(np.column_stack([traj.x, traj.y]))
    if start is not None:
        ax.plot(start[0], start[1], 'o', color='limegreen', markeredgecolor='k', markersize=10, label='start', zorder=6)
        if start[2] is not None:
            ax.annotate(
                '',
                xy=(start[0] + math.cos(start[2]), start[1] + math.sin(start[2])),
                xytext=start[:2],
                arrowprops={'arrowstyle': '->', 'color': 'darkgreen', 'linewidth': 1.5},
                zorder=6,
            )
        bounds.append(np.array([start[:2]]))
    for k, (x, y, tolerance) in enumerate(goals):
        last = k == len(goals) - 1
        ax.plot(
            x,
            y,
            '*' if last else 'D',
            color='red' if last else 'orange',
            markeredgecolor='k',
            markersize=15 if last else 8,
            label='goal' if last else ('waypoints' if k == 0 else None),
            zorder=6,
        )
        if tolerance:
            ax.add_patch(
                Circle(
                    (x, y),
                    tolerance,
                    fill=False,
                    linestyle='--',
                    edgecolor='red' if last else 'orange',
                    linewidth=1.0,
                    zorder=3,
                )
            )
        if not last:
            ax.annotate(str(k + 1), (x, y), textcoords='offset points', xytext=(6, 6), fontsize=8)
        bounds.append(
            np.array(
                [[x - (tolerance or 0.0), y - (tolerance or 0.0)], [x + (tolerance or 0.0), y + (tolerance or 0.0)]]
            )
        )
    if bounds:
        points = np.concatenate(bounds)
        low, high = points.min(axis=0) - MARGIN, points.max(axis=0) + MARGIN
        ax.set_xlim(low[0], high[0])
        ax.set_ylim(low[1], high[1])
        width, height = high - low
        fig.set_size_inches(10.0, float(np.clip(10.0 * height / max(width, 1e-6) + 1.6, 3.5, 10.0)))
    ax.set_aspect('equal', adjustable='box')
    ax.set_xlabel('x [m] (odom frame)')
    ax.set_ylabel('y [m] (odom frame)')
    ax.set_title('Fig. 7 — trajectories' + (f': scenario {scenario.name}' if scenario else ''))
    ax.grid(True, linewidth=0.4, alpha=0.6)
    fig.legend(loc='outside lower center', ncols=3, fontsize=9)
    return fig


def _no_data(ax, what: str) -> None:
    ax.text(0.5, 0.5, f'no {what} in the bags', transform=ax.transAxes, ha='center', va='center', color='0.4')


def steering_figure(runs: Sequence[RunData], labels: Sequence[str], scene: Scene) -> Figure:
    """Fig. 8: commanded steering angle δ [deg] over time [s], held between control steps; each run's reversing
    intervals (:func:`reversing_intervals`) shaded in its colour.
    """
    fig = _new_figure(10.0, 5.2)
    ax = fig.add_subplot()
    drawn = 0
    for i, (run, label) in enumerate(zip(runs, labels)):
        s = run.steering
        if not s.t.size:
            _warn(f'{run.bag}: no /drive messages, no steering curve')
            continue
        ax.step(s.t, np.degrees(s.delta), where='post', color=f'C{i}', linewidth=1.4, label=label)
        for k, (start, end) in enumerate(reversing_intervals(s)):
            ax.axvspan(
                start,
                end,
                color=f'C{i}',
                alpha=0.15,
                linewidth=0,
                label=f'{label.split(" (")[0]}: reversing (recovery)' if k == 0 else None,
            )
        drawn += 1
    if scene.vehicle is not None:
        limit = math.degrees(scene.vehicle.max_steering_angle)
        ax.axhline(limit, color='k', linestyle='--', linewidth=0.9, label=rf'$\pm\delta_{{max}}$ = ±{limit:.0f}°')
        ax.axhline(-limit, color='k', linestyle='--', linewidth=0.9)
    if not drawn:
        _no_data(ax, '/drive messages')
    ax.set_xlabel('time t [s]')
    ax.set_ylabel(r'steering angle $\delta$ [deg]')
    ax.set_title('Fig. 8 — commanded steering angle (/drive)')
    ax.grid(True, linewidth=0.4, alpha=0.6)
    fig.legend(loc='outside lower center', ncols=3, fontsize=9)
    return fig


def steering_change_figure(runs: Sequence[RunData], labels: Sequence[str], scene: Scene) -> Figure:
    """Fig. 9: change of the control action per control step Δδ [deg] over time [s], RMS in the legend."""
    fig = _new_figure(10.0, 5.2)
    ax = fig.add_subplot()
    periods = []
    for i, (run, label) in enumerate(zip(runs, labels)):
        t, d_delta = steering_changes(run.steering)
        if not t.size:
            continue
        rms = math.degrees(float(np.sqrt(np.mean(d_delta**2))))
        ax.plot(
            t,
            np.degrees(d_delta),
            color=f'C{i}',
            linewidth=0.9,
            marker='.',
            markersize=3,
            label=f'{label}: RMS {rms:.2f}°',
        )
        periods.append(np.diff(run.steering.t))
    if scene.vehicle is not None and periods:
        step = float(np.median(np.concatenate(periods)))  # [s] control period
        rate = math.degrees(scene.vehicle.max_steering_rate)
        ax.axhline(
            rate * step,
            color='k',
            linestyle='--',
            linewidth=0.9,
            label=rf'$\pm\dot\delta_{{max}}\,\Delta t$ = ±{rate * step:.2f}° ({rate:.0f}°/s × {step:.3f} s)',
        )
        ax.axhline(-rate * step, color='k', linestyle='--', linewidth=0.9)
    if not periods:
        _no_data(ax, 'two successive /drive commands')
    ax.set_xlabel('time t [s]')
    ax.set_ylabel(r'$\Delta\delta$ per control step [deg]')
    ax.set_title('Fig. 9 — change of the control action per step')
    ax.grid(True, linewidth=0.4, alpha=0.6)
    fig.legend(loc='outside lower center', ncols=3, fontsize=9)
    return fig


FIGURE_BUILDERS = (trajectory_figure, steering_figure, steering_change_figure)  # in the order of FIGURE_FILES


def write_figures(bags: Sequence[Path | str], out_dir: Path | str, scenario: Path | str | None = None) -> list[Path]:
    """Read the bags and write Figs. 7, 8 and 9 into ``out_dir`` (created); return the PNG paths.

    ``scenario`` overrides the one named in the bags' ``episode.json``. Raises ``BagError`` for an unreadable bag.
    """
    if not bags:
        raise BagError('no bag given')
    runs = [read_run(bag) for bag in bags]
    labels = run_labels(runs)
    scene = load_scene(runs, scenario)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for make, name in zip(FIGURE_BUILDERS, FIGURE_FILES):
        fig = make(runs, labels, scene)
        fig.savefig(out / name, dpi=DPI)
        paths.append(out / name)
    return paths


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: write the figures, print their paths; exit code 2 for an unreadable bag."""
    parser = argparse.ArgumentParser(
        prog='vphmpc-plot',
        description="The paper's Figs. 7-9 from recorded bags, one curve per bag: trajectories "
        'over the obstacles, commanded steering angle, change of the steering per '
        f'control step. Writes {", ".join(FIGURE_FILES)}.',
    )
    parser.add_argument('bags', nargs='+', type=Path, metavar='BAG', help='rosbag2 folders (MCAP or sqlite3)')
    parser.add_argument('--out', type=Path, default=Path('.'), metavar='DIR', help='folder for the PNGs')
    parser.add_argument(
        '--scenario',
        default=None,
        metavar='FILE',
        help="scenario to draw (name or YAML path); default: the one in the bags' episode.json",
    )
    args = parser.parse_args(argv)
    try:
        paths = write_figures(args.bags, args.out, args.scenario)
    except BagError as exc:
        print(f'vphmpc-plot: error: {exc}', file=sys.stderr)
        return 2
    for path in paths:
        print(path)
    return 0


if __name__ == '__main__':
    sys.exit(main())
