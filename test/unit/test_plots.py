"""vphmpc-plot: what Figs. 7-9 show equals what was written into synthetic bags (both storages)."""

import json
import math

import matplotlib.image
import numpy as np
import pytest
from matplotlib.patches import Circle, Polygon
from synthetic_bags import write_bag

from vphmpc_ros.apps.plots import (
    FIGURE_FILES,
    Scene,
    load_scene,
    main,
    read_run,
    reversing_intervals,
    run_labels,
    steering_change_figure,
    steering_changes,
    steering_figure,
    trajectory_figure,
)
from vphmpc_ros.recording.bag_io import BagError

# 10 odometry samples every 0.05 s: x = 0.5 k, y = 0.1 k^2 [m]; received 1 s later than stamped.
ODOM = [(1_000_000_000 + 50_000_000 * k, 0.05 * k, 0.5 * k, 0.1 * k * k) for k in range(10)]
STEERING = [0.0, 0.1, 0.3, 0.2, -0.1]  # [rad], one command every 0.05 s
DRIVE = [(1_000_000_000 + 50_000_000 * k, 0.05 * k, d) for k, d in enumerate(STEERING)]
STEERING_CHANGES = [0.1, 0.2, -0.1, -0.3]  # [rad] by hand: successive differences of STEERING

SCENARIO = """
name: plot_test
time_limit: 30.0
vehicle: manta
start: {x: -1.0, y: 0.5, yaw: 0.0}
goal: {x: 6.0, y: 2.0, tolerance: 0.8}
world:
  obstacles:
    - {type: box, x: 2.0, y: 3.0, yaw: 0.0, size_x: 1.0, size_y: 2.0}
    - {type: cylinder, x: 3.0, y: -1.0, radius: 0.5}
    - {type: wall, x1: 0.0, y1: 5.0, x2: 4.0, y2: 5.0, thickness: 0.2}
"""


def f32(values):
    """AckermannDrive fields are float32: what a bag can hold of ``values``."""
    return np.asarray(values, dtype=np.float32).astype(float)


def episode(scenario, controller, outcome='reached', time=12.25):
    return {
        'scenario': str(scenario),
        'controller': controller,
        'seed': 3,
        'vehicle': 'manta',
        'result': {'outcome': outcome, 'time': time},
    }


@pytest.fixture
def scenario_file(tmp_path):
    path = tmp_path / 'plot_test.yaml'
    path.write_text(SCENARIO)
    return path


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_read_run_extracts_the_written_values(tmp_path, storage):
    bag = write_bag(tmp_path / 'bag', storage, odom=ODOM, drive=DRIVE, goals=[(0, 6.0, 2.0), (1, 6.0, 2.0)])
    run = read_run(bag)
    np.testing.assert_allclose(run.trajectory.t, [0.05 * k for k in range(10)], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(run.trajectory.x, [0.5 * k for k in range(10)])
    np.testing.assert_array_equal(run.trajectory.y, [0.1 * k * k for k in range(10)])
    np.testing.assert_allclose(run.steering.t, [0.0, 0.05, 0.1, 0.15, 0.2], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(run.steering.delta, f32(STEERING))
    t, d_delta = steering_changes(run.steering)
    np.testing.assert_allclose(t, [0.05, 0.1, 0.15, 0.2], rtol=0, atol=1e-9)
    np.testing.assert_allclose(d_delta, STEERING_CHANGES, rtol=0, atol=1e-7)  # float32 resolution
    assert run.goals == ((6.0, 2.0),)  # the same goal twice is one goal
    assert run.info is None


def test_a_control_step_is_one_stamp_in_stamp_order_the_last_of_equal_stamps_counting(tmp_path):
    written = [(1, 0.10, 0.3), (2, 0.0, 0.0), (3, 0.05, 0.1), (4, 0.10, 0.25)]  # bag order != stamp order
    run = read_run(write_bag(tmp_path / 'bag', 'mcap', drive=written))
    np.testing.assert_allclose(run.steering.t, [0.0, 0.05, 0.10], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(run.steering.delta, f32([0.0, 0.1, 0.25]))
    np.testing.assert_allclose(steering_changes(run.steering)[1], [0.1, 0.15], rtol=0, atol=1e-7)


def test_fig8_shades_the_reversing_intervals(tmp_path):
    # eight commands 0.05 s apart: forward x2, reverse x2 (0.10-0.15 s), forward, reverse x2 to the end
    speeds = [1.0, 1.0, -0.3, -0.3, 0.5, 0.0, -0.3, -0.3]
    drive = [(k, 0.05 * k, 0.0, v) for k, v in enumerate(speeds)]
    run = read_run(write_bag(tmp_path / 'bag', 'mcap', drive=drive, episode={'controller': 'vphmpc'}))
    np.testing.assert_allclose(run.steering.speed, f32(speeds))
    # a run of reversing commands shades until the next command's stamp, the last one until the last stamp
    np.testing.assert_allclose(reversing_intervals(run.steering), [(0.10, 0.20), (0.30, 0.35)], atol=1e-9)
    ax = steering_figure([run], ['vphmpc'], Scene(None, None)).axes[0]
    shaded = ax.patches  # nothing else is drawn as a patch in Fig. 8
    x_ranges = [(p.get_x(), p.get_x() + p.get_width()) for p in shaded]
    np.testing.assert_allclose(x_ranges, [(0.10, 0.20), (0.30, 0.35)], atol=1e-9)
    labels = [p.get_label() for p in shaded]
    assert labels == ['vphmpc: reversing (recovery)', None]  # one legend entry per run


def test_unstamped_messages_are_placed_at_their_receive_time(tmp_path):
    odom = [(2_000_000_000, 0.0, 0.0, 0.0), (2_500_000_000, 0.0, 1.0, 0.0), (3_000_000_000, 0.0, 2.0, 0.0)]
    run = read_run(write_bag(tmp_path / 'bag', 'sqlite3', odom=odom))
    np.testing.assert_allclose(run.trajectory.t, [2.0, 2.5, 3.0], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(run.trajectory.x, [0.0, 1.0, 2.0])


def _line(ax, label):
    lines = [line for line in ax.get_lines() if line.get_label().startswith(label)]
    assert len(lines) == 1, [line.get_label() for line in ax.get_lines()]
    return lines[0]


def test_the_figures_draw_the_bags_data_and_the_scenario(tmp_path, scenario_file):
    smooth = write_bag(tmp_path / 'run_a', 'mcap', odom=ODOM, drive=DRIVE, episode=episode(scenario_file, 'vphmpc'))
    shifted = [(r, t, x, y + 1.0) for r, t, x, y in ODOM]
    other = write_bag(
        tmp_path / 'run_b',
        'sqlite3',
        odom=shifted,
        drive=DRIVE[:2],
        episode=episode(scenario_file, 'vph_only', outcome='collision', time=3.5),
    )
    runs = [read_run(smooth), read_run(other)]
    labels = run_labels(runs)
    assert labels == ['vphmpc (reached, 12.2 s)', 'vph_only (collision, 3.5 s)']
    scene = load_scene(runs)
    assert scene.scenario.name == 'plot_test' and scene.vehicle.name == 'manta'

    ax = trajectory_figure(runs, labels, scene).axes[0]
    line = _line(ax, 'vphmpc')
    np.testing.assert_array_equal(line.get_xdata(), [0.5 * k for k in range(10)])
    np.testing.assert_array_equal(line.get_ydata(), [0.1 * k * k for k in range(10)])
    np.testing.assert_array_equal(_line(ax, 'vph_only').get_ydata(), [0.1 * k * k + 1.0 for k in range(10)])
    assert ax.get_aspect() == 1.0
    polygons = sorted((p.get_xy()[:4] for p in ax.patches if isinstance(p, Polygon)), key=lambda c: c[:, 1].min())
    assert len(polygons) == 2  # the box and the wall
    np.testing.assert_allclose(
        sorted(map(tuple, polygons[0])), [(1.5, 2.0), (1.5, 4.0), (2.5, 2.0), (2.5, 4.0)], atol=1e-12
    )
    # the wall: 4 m long plus thickness/2 at both ends, 0.2 m thick
    np.testing.assert_allclose(
        sorted(map(tuple, polygons[1])), [(-0.1, 4.9), (-0.1, 5.1), (4.1, 4.9), (4.1, 5.1)], atol=1e-12
    )
    circles = {(c.center, c.radius) for c in ax.patches if isinstance(c, Circle)}
    assert circles == {((3.0, -1.0), 0.5), ((6.0, 2.0), 0.8)}  # the cylinder, the goal's tolerance
    assert tuple(_line(ax, 'start').get_xydata()[0]) == (-1.0, 0.5)
    assert tuple(_line(ax, 'goal').get_xydata()[0]) == (6.0, 2.0)
    x_low, x_high = ax.get_xlim()
    assert x_low <= -1.0 and x_high >= 6.8  # start and the goal's tolerance circle are in view

    ax = steering_figure(runs, labels, scene).axes[0]
    np.testing.assert_allclose(_line(ax, 'vphmpc').get_ydata(), [math.degrees(d) for d in STEERING], atol=1e-5)
    np.testing.assert_allclose(_line(ax, 'vphmpc').get_xdata(), [0.0, 0.05, 0.1, 0.15, 0.2], atol=1e-9)
    limit = _line(ax, r'$\pm\delta_{max}$')
    assert limit.get_ydata()[0] == pytest.approx(30.0)  # manta, Table I
    assert '[s]' in ax.get_xlabel() and '[deg]' in ax.get_ylabel()

    ax = steering_change_figure(runs, labels, scene).axes[0]
    np.testing.assert_allclose(_line(ax, 'vphmpc').get_ydata(), [math.degrees(d) for d in STEERING_CHANGES], atol=1e-5)
    rms = math.degrees(math.sqrt(sum(d * d for d in STEERING_CHANGES) / 4))  # 10.69 deg
    assert f'RMS {rms:.2f}°' in _line(ax, 'vphmpc').get_label()
    # the rate limit per step: 70 deg/s over the 0.05 s control period
    assert _line(ax, r'$\pm\dot\delta_{max}').get_ydata()[0] == pytest.approx(3.5)


def test_labels_fall_back_to_the_bag_name_and_tell_equal_controllers_apart(tmp_path, scenario_file):
    plain = write_bag(tmp_path / 'plain_bag', 'mcap', drive=DRIVE)
    first = write_bag(tmp_path / 'seed1', 'mcap', drive=DRIVE, episode={'controller': 'vphmpc'})
    second = write_bag(tmp_path / 'seed2', 'mcap', drive=DRIVE, episode={'controller': 'vphmpc'})
    assert run_labels([read_run(b) for b in (plain, first, second)]) == [
        'plain_bag',
        'vphmpc [seed1]',
        'vphmpc [seed2]',
    ]


def test_without_a_loadable_scenario_the_start_and_goals_come_from_the_bag(tmp_path, capsys):
    bag = write_bag(
        tmp_path / 'bag',
        'mcap',
        odom=ODOM,
        goals=[(0, 3.0, 1.0), (1, 7.0, 2.0)],
        episode=episode(tmp_path / 'missing.yaml', 'vphmpc'),
    )
    runs = [read_run(bag)]
    scene = load_scene(runs)
    assert scene.scenario is None
    assert 'obstacles not drawn' in capsys.readouterr().err
    ax = trajectory_figure(runs, run_labels(runs), scene).axes[0]
    assert tuple(_line(ax, 'start').get_xydata()[0]) == (0.0, 0.0)  # the first /odom pose
    assert tuple(_line(ax, 'goal').get_xydata()[0]) == (7.0, 2.0)  # the last /goal_pose
    assert tuple(_line(ax, 'waypoints').get_xydata()[0]) == (3.0, 1.0)
    assert not [p for p in ax.patches if isinstance(p, Polygon)]


def test_command_line_writes_three_pngs(tmp_path, scenario_file, capsys):
    a = write_bag(tmp_path / 'a', 'mcap', odom=ODOM, drive=DRIVE, episode=episode(scenario_file, 'vphmpc'))
    b = write_bag(tmp_path / 'b', 'sqlite3', odom=ODOM, drive=DRIVE, episode=episode(scenario_file, 'vph_only'))
    out = tmp_path / 'figures'
    assert main([str(a), str(b), '--out', str(out)]) == 0
    printed = capsys.readouterr().out.split()
    assert printed == [str(out / name) for name in FIGURE_FILES]
    for name in FIGURE_FILES:
        image = matplotlib.image.imread(out / name)
        assert image.shape[0] >= 400 and image.shape[1] >= 1000, name
        assert image[..., :3].std() > 0.05, name  # not a blank canvas


def test_command_line_names_an_unreadable_bag(tmp_path, capsys):
    assert main([str(tmp_path / 'no_such_bag'), '--out', str(tmp_path)]) == 2
    assert 'no_such_bag' in capsys.readouterr().err


def test_a_broken_episode_file_is_an_error_naming_it(tmp_path):
    bag = write_bag(tmp_path / 'bag', 'mcap', drive=DRIVE)
    (bag / 'episode.json').write_text(json.dumps({'controller': 7}))
    with pytest.raises(BagError, match="episode.json: field 'controller'"):
        read_run(bag)
