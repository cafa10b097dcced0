"""Scenario files: the shipped ones load, the format's geometry, and broken files fail naming file and field."""

import copy
import math
import re

import numpy as np
import pytest
import yaml

from vphmpc_sim.geometry import Box, Cylinder
from vphmpc_sim.scenario import ScenarioError, load_scenario, scenario_from_dict, shipped_scenarios

GOOD = {
    'name': 'test',
    'time_limit': 10.0,
    'vehicle': 'manta',
    'start': {'x': 0.0, 'y': 0.0, 'yaw': 0.0},
    'goal': {'x': 10.0, 'y': 0.0, 'tolerance': 0.5},
    'world': {
        'obstacles': [
            {'type': 'box', 'x': 5.0, 'y': 1.0, 'yaw': 0.5, 'size_x': 1.0, 'size_y': 2.0},
            {'type': 'cylinder', 'x': 8.0, 'y': -1.0, 'radius': 0.5},
            {'type': 'wall', 'x1': 0.0, 'y1': 3.0, 'x2': 0.0, 'y2': 13.0, 'thickness': 0.2},
        ]
    },
}


def with_change(path, value):
    """GOOD with the entry at ``path`` (a tuple of keys/indices) set to ``value`` (or deleted when ...)."""
    data = copy.deepcopy(GOOD)
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is Ellipsis:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


def test_every_shipped_scenario_loads():
    names = shipped_scenarios()
    assert {'paper_like', 'empty', 'wall_gap', 'forest', 'corridor', 'u_trap', 'office'} <= set(names)
    for name in names:
        scenario = load_scenario(name)
        assert scenario.name == name and scenario.time_limit > 0


def test_paper_like_goal_is_about_40_m_ahead_with_obstacles_between():
    s = load_scenario('paper_like')
    assert math.hypot(s.goal.x - s.start.x, s.goal.y - s.start.y) == pytest.approx(40.0, abs=5.0)
    assert all(s.start.x < o.x < s.goal.x for o in (*s.world.boxes, *s.world.cylinders))


def test_forest_has_200_trees_and_the_map_scenario_has_a_grid():
    assert len(load_scenario('forest').world.cylinders) == 200
    office = load_scenario('office')
    assert office.world.grid is not None and 0 < len(office.world.map_boxes) < office.world.grid.blocked.sum()


def test_primitives_and_wall_geometry():
    s = scenario_from_dict(GOOD)
    box, wall = s.world.boxes
    assert box == Box(5.0, 1.0, 0.5, 1.0, 2.0)
    assert s.world.cylinders == (Cylinder(8.0, -1.0, 0.5),)
    # a wall from (0, 3) to (0, 13): centre (0, 8), along +y, 10 m long plus thickness/2 at both ends
    assert (wall.x, wall.y, wall.yaw, wall.size_x, wall.size_y) == pytest.approx((0.0, 8.0, math.pi / 2, 10.2, 0.2))
    assert s.goal.tolerance == 0.5 and len(s.waypoints) == 1


def test_waypoints_in_order_with_default_tolerance():
    data = with_change(('goal',), Ellipsis)
    data['waypoints'] = [{'x': 1.0, 'y': 2.0}, {'x': 3.0, 'y': 4.0, 'tolerance': 2.0}]
    s = scenario_from_dict(data)
    assert [(w.x, w.y, w.tolerance) for w in s.waypoints] == [(1.0, 2.0, 1.0), (3.0, 4.0, 2.0)]
    assert s.goal == s.waypoints[-1]


@pytest.mark.parametrize(
    ('path', 'value', 'field'),
    [
        (('time_limit',), Ellipsis, 'time_limit'),
        (('time_limit',), 'ten', 'time_limit'),
        (('time_limit',), -1.0, 'time_limit'),
        (('start',), Ellipsis, 'start'),
        (('start', 'x'), None, 'start.x'),
        (('goal', 'y'), math.nan, 'goal.y'),
        (('goal', 'tolerance'), 0.0, 'goal.tolerance'),
        (('vehicle',), 'no_such_vehicle', 'vehicle'),
        (('vehicle',), 3, 'vehicle'),
        (('world', 'obstacles', 0, 'type'), 'pyramid', 'world.obstacles[0].type'),
        (('world', 'obstacles', 1, 'radius'), Ellipsis, 'world.obstacles[1].radius'),
        (('world', 'obstacles', 1, 'height'), 2.0, 'world.obstacles[1].height'),
        (('world', 'obstacles', 2, 'y2'), 3.0, 'world.obstacles[2]'),  # a wall of zero length
        (('world', 'obstacles'), {'type': 'box'}, 'world.obstacles'),
        (('world', 'map'), 'missing/map.yaml', 'world.map'),
        (('colour',), 'red', 'colour'),
        (('start',), {'x': 7.6, 'y': -0.6}, 'start'),  # the body covers (8, -0.6), 0.4 m from the cylinder's centre
    ],
)
def test_bad_fields_are_named(path, value, field):
    with pytest.raises(ScenarioError, match=re.escape(f"field '{field}")) as err:
        scenario_from_dict(with_change(path, value), source='bad.yaml')
    assert err.value.args[0].startswith('bad.yaml: ')


def test_goal_and_waypoints_are_exclusive():
    data = with_change(('waypoints',), [{'x': 1.0, 'y': 1.0}])
    with pytest.raises(ScenarioError, match="exactly one of 'goal' and 'waypoints'"):
        scenario_from_dict(data)


def test_file_errors_name_the_file_and_relative_paths_resolve_against_it(tmp_path):
    folder = tmp_path / 'scen'
    (folder / 'maps').mkdir(parents=True)
    pixels = np.full((10, 10), 254, np.uint8)
    pixels[:, 9] = 0
    (folder / 'maps' / 'm.pgm').write_bytes(b'P5\n10 10\n255\n' + pixels.tobytes())
    (folder / 'maps' / 'm.yaml').write_text(
        'image: m.pgm\nresolution: 1.0\norigin: [-5.0, -5.0, 0.0]\nnegate: 0\n'
        'occupied_thresh: 0.65\nfree_thresh: 0.196\n'
    )
    data = with_change(('world', 'map'), 'maps/m.yaml')
    path = folder / 'ok.yaml'
    path.write_text(yaml.safe_dump(data))
    scenario = load_scenario(path)
    # the right-most column (x from 4 to 5 m) is a wall: one box of 1 x 10 m
    assert len(scenario.world.map_boxes) == 1 and scenario.world.map_boxes[0].x == pytest.approx(4.5)
    broken = folder / 'broken.yaml'
    broken.write_text('name: [unclosed\n')
    with pytest.raises(ScenarioError, match=str(broken)):
        load_scenario(broken)
    with pytest.raises(ScenarioError, match=str(folder / 'nothing.yaml')):
        load_scenario(folder / 'nothing.yaml')


def test_start_clear_check_can_be_skipped_for_foreign_vehicles():
    data = with_change(('start',), {'x': 5.0, 'y': 1.0})  # inside the box
    assert scenario_from_dict(data, check_vehicle=False).start.x == 5.0


@pytest.mark.parametrize(
    ('goal', 'obstacle'),
    [
        # the box of GOOD: centre (5, 1), 1 x 2 m turned by 0.5 rad; its centre and a point 0.9 m along its long
        # side (inside: 0.9 < 1.0), which the unturned box (half size_y 1.0 along y) would also hold
        ((5.0, 1.0), 'world.obstacles[0]'),
        ((5.0 - 0.9 * math.sin(0.5), 1.0 + 0.9 * math.cos(0.5)), 'world.obstacles[0]'),
        ((8.0, -1.5), 'world.obstacles[1]'),  # on the cylinder's edge (radius 0.5 about (8, -1))
        ((0.05, 8.0), 'world.obstacles[2]'),  # inside the 0.2 m wall x = 0, y 3..13
    ],
)
def test_a_goal_inside_an_obstacle_is_rejected_naming_the_file_the_field_and_the_obstacle(goal, obstacle):
    data = with_change(('goal',), {'x': goal[0], 'y': goal[1]})
    with pytest.raises(
        ScenarioError, match=rf"my\.yaml: field 'goal': .* inside an obstacle \({re.escape(obstacle)}\)"
    ):
        scenario_from_dict(data, 'my.yaml', check_vehicle=False)


def test_a_waypoint_inside_an_obstacle_is_rejected_and_points_just_outside_are_not():
    data = with_change(('goal',), ...)
    data['waypoints'] = [{'x': 3.0, 'y': 0.0}, {'x': 8.0, 'y': -1.0}, {'x': 10.0, 'y': 0.0}]  # the second: cylinder
    with pytest.raises(ScenarioError, match=r"field 'waypoints\[1\]': \(8.0, -1.0\) lies inside an obstacle"):
        scenario_from_dict(data, check_vehicle=False)
    data['waypoints'][1] = {'x': 8.0, 'y': -1.51}  # 1 cm outside the cylinder's edge
    assert len(scenario_from_dict(data, check_vehicle=False).waypoints) == 3
    # 1 cm beyond the box's long side (half size 1.0 m along its turned y axis): free
    beside = {'x': 5.0 - 1.01 * math.sin(0.5), 'y': 1.0 + 1.01 * math.cos(0.5)}
    assert scenario_from_dict(with_change(('goal',), beside), check_vehicle=False).goal.x == pytest.approx(beside['x'])


def test_a_goal_in_a_blocked_map_cell_is_rejected(tmp_path):
    (tmp_path / 'm.pgm').write_bytes(
        b'P5\n10 10\n255\n'
        + np.where(np.arange(10) == 9, 0, 254).astype(np.uint8).reshape(1, 10).repeat(10, axis=0).tobytes()
    )
    (tmp_path / 'm.yaml').write_text(
        'image: m.pgm\nresolution: 1.0\norigin: [-5.0, -5.0, 0.0]\nnegate: 0\n'
        'occupied_thresh: 0.65\nfree_thresh: 0.196\n'
    )
    data = with_change(('world', 'map'), 'm.yaml')
    data['goal'] = {'x': 4.5, 'y': 0.0}  # the map's right-most column, x from 4 to 5 m, is blocked
    with pytest.raises(ScenarioError, match=r"field 'goal': .* inside an obstacle \(world\.map\)"):
        scenario_from_dict(data, str(tmp_path / 's.yaml'), base_dir=tmp_path, check_vehicle=False)
    data['goal'] = {'x': 3.9, 'y': 0.0}
    assert scenario_from_dict(data, str(tmp_path / 's.yaml'), base_dir=tmp_path, check_vehicle=False).goal.x == 3.9
