"""The demo's table (vphmpc_ros/apps/demo.py): the README shows the table of a `make demo` run, never one typed by
hand. `make demo` writes the table into the README and its metrics into docs/demo/results.json; this test checks
that the README's table is the one those metrics make, and the table's format by hand."""

import math
from pathlib import Path

import pytest

from vphmpc_ros.apps.demo import (
    TABLE_END,
    TABLE_START,
    format_table,
    results_from_json,
    results_json,
    table_in,
    with_table,
)
from vphmpc_ros.apps.runner import EpisodeResult, SteeringStats
from vphmpc_ros.core.registry import PAPER_CONTROLLERS

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / 'docs' / 'demo' / 'results.json'


def test_the_readme_table_is_the_one_make_demo_wrote():
    results = results_from_json(RESULTS.read_text())
    assert table_in((ROOT / 'README.md').read_text()) == format_table(results)


def test_the_recorded_demo_compares_the_three_controllers_and_the_paper_run_is_clean():
    results = {r.controller: r for r in results_from_json(RESULTS.read_text())}
    assert tuple(results) == PAPER_CONTROLLERS == ('vph_only', 'paper', 'vphmpc')
    paper = results['paper']
    assert paper.outcome == 'reached' and paper.steering.rate_limit_violations == 0


def result(controller, **steering):
    return EpisodeResult(
        'paper_like',
        controller,
        'manta',
        0,
        'reached',
        time=40.0,
        path_length=39.5,
        min_clearance=0.1234,
        steering=SteeringStats(**steering),
    )


def test_table_by_hand():
    row = result(
        'paper',
        max_abs_steering_rate_deg_s=70.0,
        rms_delta_steering_deg=0.6,
        rms_delta_steering_forward_deg=0.55,
        steering_travel_deg=400.0,
        steering_travel_forward_deg=380.25,
        reversing_steps=0,
        rate_limit_violations=0,
    )
    lines = format_table([row]).splitlines()
    assert len(lines) == 3 and lines[0].count('|') == lines[2].count('|') == 11
    assert lines[2] == '| paper | reached | 40.00 | 39.50 | 0.123 | 70.0 | 0.600 / 0.550 | 400.0 / 380.2 | 0 | 0 |'
    # a NaN (the JSON's null: a run the simulator wrote no clearance for) is '-', not 'nan'
    no_clearance = result('vph_only')
    no_clearance.min_clearance = math.nan
    assert '| 39.50 | - | 0.0 |' in format_table([no_clearance]).splitlines()[2]


def test_results_json_round_trip_keeps_what_the_table_shows():
    rows = [result('paper', rms_delta_steering_deg=0.6, steering_travel_deg=12.5, reversing_steps=3)]
    rows[0].time = math.nan
    back = results_from_json(results_json(rows))
    assert format_table(back) == format_table(rows)
    assert math.isnan(back[0].time) and back[0].steering == rows[0].steering


def test_with_table_replaces_only_the_block():
    text = f'intro\n{TABLE_START}\nold\n{TABLE_END}\nrest\n'
    new = with_table(text, '| a |')
    assert new == f'intro\n{TABLE_START}\n| a |\n{TABLE_END}\nrest\n'
    assert table_in(new) == '| a |'
    with pytest.raises(ValueError, match='no demo table'):
        with_table('no markers', '| a |')
