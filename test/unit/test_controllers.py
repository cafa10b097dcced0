"""The registry of controller names and the builder (vphmpc_ros/core/registry.py, controllers.py): every name builds
a controller of the interface, in its family; the names the runner, the benchmark and the demo use are the
registry's."""

import math

import pytest

from vphmpc_ros.core.baselines import DwaController, FtgController
from vphmpc_ros.core.controllers import build_controller
from vphmpc_ros.core.guards import GuardedController
from vphmpc_ros.core.mpc import MpcController, VphOnlyController, params_for_vehicle
from vphmpc_ros.core.registry import (
    CONTROLLER_NAMES,
    PAPER_CONTROLLERS,
    Family,
    controllers_of,
    family_of,
    vph_variant_of,
)
from vphmpc_ros.core.vehicle import load_vehicle

MANTA = load_vehicle('manta')


def test_the_registry_lists_the_five_controllers_in_two_families():
    assert CONTROLLER_NAMES == ('vphmpc', 'paper', 'vph_only', 'ftg', 'dwa')
    assert controllers_of(Family.HEADING) == ('vphmpc', 'paper', 'vph_only')
    assert controllers_of(Family.SCAN) == ('ftg', 'dwa')
    assert PAPER_CONTROLLERS == ('vph_only', 'paper', 'vphmpc')


def test_only_the_paper_controller_runs_on_the_paper_literal_vph():
    assert [vph_variant_of(name) for name in CONTROLLER_NAMES] == ['ours', 'paper', 'ours', 'ours', 'ours']
    with pytest.raises(ValueError, match="parameter 'controller'"):
        vph_variant_of('pid')


def test_the_paper_controller_is_the_mpc_as_printed():
    controller = build_controller('paper', params_for_vehicle(MANTA, reference_speed=0.8), MANTA)
    assert type(controller) is MpcController  # no guard layer: no path check, no recovery
    assert controller.params.relinearize is False  # linearised about the reference (§II)
    # no turning law: 80 degrees off the desired heading, ours slows to max(0.3, 0.8 cos 80°) = 0.3 m/s, the
    # paper's MPC keeps v_r = 0.8 m/s (free distance and goal far: no other reduction)
    turn = math.radians(80.0)
    ours = build_controller('vphmpc', params_for_vehicle(MANTA, reference_speed=0.8), MANTA).mpc
    assert ours.follow([0.0, 0.0, 0.0], turn, 0.0, math.inf, 100.0).command.speed == pytest.approx(0.3)
    assert controller.follow([0.0, 0.0, 0.0], turn, 0.0, math.inf, 100.0).command.speed == pytest.approx(0.8)


@pytest.mark.parametrize('name', ['pid', '', None, 'VPHMPC'])
def test_an_unknown_name_is_refused_naming_the_parameter(name):
    with pytest.raises(ValueError, match="parameter 'controller'"):
        family_of(name)
    with pytest.raises(ValueError, match="parameter 'controller'"):
        build_controller(name, params_for_vehicle(MANTA), MANTA)


@pytest.mark.parametrize(
    'name, kind',
    [
        ('vphmpc', GuardedController),
        ('paper', MpcController),
        ('vph_only', VphOnlyController),
        ('ftg', FtgController),
        ('dwa', DwaController),
    ],
)
def test_every_name_builds_its_controller(name, kind):
    controller = build_controller(name, params_for_vehicle(MANTA, reference_speed=0.8), MANTA)
    assert isinstance(controller, kind)
    assert callable(controller.step) and callable(controller.brake) and controller.stats.steps == 0


def test_scan_baselines_are_capped_at_the_reference_speed():
    for name in controllers_of(Family.SCAN):
        controller = build_controller(name, params_for_vehicle(MANTA, reference_speed=0.8), MANTA)
        assert controller.params.max_speed == 0.8  # the MPC's v_r, not the manta's 2 m/s


def test_apps_and_bench_take_the_names_from_the_registry():
    from vphmpc_ros.apps import demo, runner
    from vphmpc_ros.bench import cli, summary

    assert runner.CONTROLLERS == cli.CONTROLLERS == summary.CONTROLLER_ORDER == CONTROLLER_NAMES
    assert demo.CONTROLLERS == PAPER_CONTROLLERS
