"""vphmpc-bench's pure parts: rows and results.csv, resume, aggregation and the summary on rows computed by hand,
suite detection and selection, the episode plan, the progress line, and the scheduler with fake runners (no ROS)."""

import dataclasses
import hashlib
import io
import json
import math
import shutil
import sys
from pathlib import Path

import pytest

from vphmpc_ros.bench import BenchmarkDataError, benchmarks_dir
from vphmpc_ros.bench.barn import PUBLISHED_DWA
from vphmpc_ros.bench.cli import (
    EpisodeFiles,
    Progress,
    build_parser,
    estimate_remaining,
    finished_row,
    format_duration,
    format_progress,
    judge_plan,
    oracle_spec,
    parse_controllers,
    run_episodes,
    verdicts_of,
)
from vphmpc_ros.bench.figures import FIGURE_FILES, write_figures
from vphmpc_ros.bench.oracle import OracleParams
from vphmpc_ros.bench.results import (
    FIELDS,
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
from vphmpc_ros.bench.suites import (
    Suite,
    builtin_suite,
    detect_format,
    folder_suite,
    plan_episodes,
    safe_name,
    spread,
)
from vphmpc_ros.bench.summary import RunInfo, aggregate, family_success, summary_markdown
from vphmpc_sim.scenario import load_scenario

DATA = benchmarks_dir()  # $VPHMPC_BENCHMARKS_DIR, else <repo>/../shared/benchmarks, as the bench reads it


def spec(
    scenario='s1', controller='vphmpc', suite='builtin', kind='builtin', reference=12.0, seed=0, family='wall_gap'
):
    return EpisodeSpec(
        suite=suite,
        kind=kind,
        family=family,
        scenario=scenario,
        controller=controller,
        seed=seed,
        scenario_file=f'/nowhere/{scenario}.yaml',
        reference_path_length=reference,
        time_limit=30.0,
    )


def row(controller='vphmpc', outcome='reached', suite='builtin', family='forest', scenario='s', **values):
    return EpisodeRow(
        suite=suite, family=family, scenario=scenario, controller=controller, seed=0, outcome=outcome, **values
    )


def same(a: EpisodeRow, b: EpisodeRow) -> bool:
    """Field by field, NaN equal to NaN."""
    for name in FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
            continue
        if x != y:
            return False
    return True


# --- rows and results.csv --------------------------------------------------------------------------------------

RESULT = {  # what vphmpc-run writes (NaN as null), trimmed to the fields the row reads
    'outcome': 'reached',
    'time': 12.0,
    'path_length': 15.0,
    'min_clearance': 0.42,
    'missed_deadlines': 1,
    'steering': {
        'rms_delta_steering_deg': 0.8,
        'rate_limit_violations': 3,
        'max_abs_steering_rate_deg_s': 65.0,
        'rms_delta_steering_forward_deg': 0.6,
        'steering_travel_deg': 120.0,
        'steering_travel_forward_deg': 90.0,
        'reversing_steps': 7,
    },
    'latency_ms': {'mpc_node': {'p50': 1.0, 'p99': 4.5}, 'sim_node': {'p50': 9.0, 'p99': 99.0}},
    'error': '',
    'wall_time': 7.5,
}


def test_row_from_result_takes_the_controller_latency_and_the_path_ratio():
    r = row_from_result(spec(reference=12.0), RESULT)
    assert (r.outcome, r.time, r.path_length, r.min_clearance) == ('reached', 12.0, 15.0, 0.42)
    assert r.path_length_ratio == pytest.approx(15.0 / 12.0)
    assert r.latency_p99_ms == 4.5  # mpc_node's, not the simulator's
    assert (r.rate_limit_violations, r.missed_deadlines, r.rms_delta_steering_deg) == (3, 1, 0.8)
    assert (r.rms_delta_steering_forward_deg, r.steering_travel_deg, r.steering_travel_forward_deg) == (0.6, 120, 90)
    assert r.reversing_steps == 7
    assert math.isnan(r.barn_score)  # not a BARN suite


def test_barn_rows_carry_the_challenge_score():
    # L = 10 m: OT = 5 s; AT = 12 s lies in [2 OT, 8 OT] = [10, 40] s -> 5/12
    barn = spec(suite='barn', kind='barn', reference=10.0)
    assert row_from_result(barn, RESULT).barn_score == pytest.approx(5.0 / 12.0)
    # AT = 6 s < 2 OT: clipped to 10 s -> 0.5; a collision scores 0; an episode that could not run too
    assert row_from_result(barn, {**RESULT, 'time': 6.0}).barn_score == pytest.approx(0.5)
    assert row_from_result(barn, {**RESULT, 'outcome': 'collision'}).barn_score == 0.0
    assert error_row(barn, 'boom').barn_score == 0.0


def test_no_clearance_means_no_obstacle_was_near_and_no_reference_means_no_ratio():
    r = row_from_result(spec(reference=math.nan), {**RESULT, 'min_clearance': None})
    assert r.min_clearance == math.inf
    assert math.isnan(r.path_length_ratio)


def test_a_runner_error_without_message_still_says_so():
    r = row_from_result(spec(), {'outcome': 'error', 'error': ''})
    assert r.outcome == 'error' and r.error


def test_csv_round_trip_keeps_nan_inf_and_missing_counts(tmp_path):
    rows = [
        row_from_result(spec(), RESULT),
        row_from_result(spec('s2'), {**RESULT, 'min_clearance': None}),
        error_row(spec('s3'), 'runner exit code 2: scenario: bad\nfile', 3.0),
    ]
    path = tmp_path / 'results.csv'
    for r in rows:
        append_row(path, r)
    back = read_rows(path)
    assert len(back) == 3 and same(rows[0], back[0]) and same(rows[1], back[1])
    assert back[1].min_clearance == math.inf
    # one line per row: a message's line breaks become spaces
    assert back[2].rate_limit_violations is None and back[2].error == 'runner exit code 2: scenario: bad file'
    assert same(back[2], error_row(spec('s3'), 'runner exit code 2: scenario: bad file', 3.0))
    assert path.read_text().splitlines()[0] == ','.join(FIELDS)  # one header


def test_results_of_another_format_are_refused_with_the_file_named(tmp_path):
    other = tmp_path / 'results.csv'
    other.write_text('suite,scenario\nbuiltin,s1\n')
    with pytest.raises(ResultsFileError, match='columns'):
        read_rows(other)
    write_rows(other, [row()])
    other.write_text(other.read_text().replace('reached', 'exploded'))
    with pytest.raises(ResultsFileError, match='line 2.*outcome'):
        read_rows(other)
    assert read_rows(tmp_path / 'absent.csv') == []


def test_pending_skips_finished_episodes_and_plans_each_once():
    plan = [spec('a'), spec('a', 'dwa'), spec('b'), spec('b', 'dwa'), spec('a')]
    done = [row('vphmpc', scenario='a'), row('dwa', scenario='b')]
    assert [(s.scenario, s.controller) for s in pending(plan, done)] == [('a', 'dwa'), ('b', 'vphmpc')]
    # another seed or suite is another episode
    assert pending([spec('a', seed=1)], done) == [spec('a', seed=1)]
    assert pending([spec('a', suite='barn')], done) == [spec('a', suite='barn')]


def test_finished_row_of_a_crashed_or_silent_runner(tmp_path):
    files = EpisodeFiles(tmp_path / 'r.json', tmp_path, None)
    crashed = finished_row(spec(), -11, files, 'starting\nSegmentation fault\n\n', 2.0)
    assert crashed.outcome == 'error' and crashed.error == 'runner exit code -11: Segmentation fault'
    silent = finished_row(spec(), 0, files, '', 2.0)  # exit 0 but no result file
    assert silent.outcome == 'error' and 'unreadable' in silent.error
    files.result.write_text(json.dumps(RESULT))
    assert finished_row(spec(), 0, files, '', 2.0).outcome == 'reached'


def commands(*speeds, start=0.0, period=0.05):
    """A runner result whose simulator acted on commands of these speeds [m/s], one per control period."""
    rows = [[start + k * period, 0.1, v] for k, v in enumerate(speeds)]
    return {**RESULT, 'sim': {'commands': {'columns': ['stamp', 'steering_angle', 'speed'], 'rows': rows}}}


def test_reversing_share_and_recoveries_from_the_commands():
    # 10 commands: forward, stop, reverse x2, forward x2, reverse x3, stop: 5 reversing, entered twice
    r = row_from_result(spec(), commands(1.0, 0.0, -0.5, -0.5, 0.3, 0.3, -0.2, -0.2, -0.2, 0.0))
    assert r.reversing_share == pytest.approx(0.5) and r.recoveries == 2
    # reversing from the first command is a recovery too; the order is the stamps', not the list's
    result = commands(-1.0, -1.0, 1.0)
    result['sim']['commands']['rows'].reverse()
    r = row_from_result(spec(), result)
    assert r.reversing_share == pytest.approx(2 / 3) and r.recoveries == 1
    # no commands listed: unknown, not zero
    r = row_from_result(spec(), RESULT)
    assert math.isnan(r.reversing_share) and r.recoveries is None


def test_a_stuck_outcome_passes_through_and_failures_keep_their_replay_command(tmp_path):
    stuck = row_from_result(spec('s 1', 'dwa', suite='my barn', seed=3), {**RESULT, 'outcome': 'stuck'})
    assert stuck.outcome == 'stuck'
    # the scenario file as plan_episodes writes it: file-name-safe suite and scenario
    expected = 'vphmpc-run --scenario scenarios/my_barn/s_1.yaml --controller dwa --seed 3 --record bag'
    assert stuck.replay == expected
    assert error_row(spec('s 1', 'dwa', suite='my barn', seed=3), 'boom').replay == expected
    assert row_from_result(spec(), RESULT).replay == ''  # reached: nothing to replay
    append_row(tmp_path / 'results.csv', stuck)
    (back,) = read_rows(tmp_path / 'results.csv')
    assert same(back, stuck)
    text = summary_markdown([back], INFO)
    assert f'| stuck | - | 12.0 | - | `{expected}` |' in text


def test_rows_carry_the_oracle_verdict_of_their_scenario():
    judged = dataclasses.replace(spec(), feasible='no', oracle_path_length=math.nan)
    assert row_from_result(judged, RESULT).feasible == 'no' and error_row(judged, 'x').feasible == 'no'
    rows = [row(scenario='a'), row(scenario='b', feasible='yes', oracle_path_length=3.0)]
    same_rows, changed = with_oracle(rows, {('builtin', 'b'): ('yes', 3.0)})
    assert not changed and same_rows == rows
    updated, changed = with_oracle(rows, {('builtin', 'a'): ('unknown', math.nan), ('barn', 'b'): ('no', math.nan)})
    assert changed and updated[0].feasible == 'unknown' and updated[1].feasible == 'yes'


def test_a_broken_verdict_in_results_is_refused(tmp_path):
    path = tmp_path / 'results.csv'
    write_rows(path, [row(feasible='yes')])
    path.write_text(path.read_text().replace(',yes,', ',maybe,'))
    with pytest.raises(ResultsFileError, match='feasible'):
        read_rows(path)


def tiny_suite():
    """Two hand worlds for the oracle: a clear corridor (feasible) and the same closed by a wall (infeasible)."""
    walls = [
        {'type': 'box', 'x': 1.0, 'y': -0.55, 'yaw': 0.0, 'size_x': 4.2, 'size_y': 0.1},
        {'type': 'box', 'x': 1.0, 'y': 0.55, 'yaw': 0.0, 'size_x': 4.2, 'size_y': 0.1},
        {'type': 'box', 'x': -1.05, 'y': 0.0, 'yaw': 0.0, 'size_x': 0.1, 'size_y': 1.2},
        {'type': 'box', 'x': 3.05, 'y': 0.0, 'yaw': 0.0, 'size_x': 0.1, 'size_y': 1.2},
    ]
    blocked = walls + [{'type': 'box', 'x': 1.0, 'y': 0.0, 'yaw': 0.0, 'size_x': 0.1, 'size_y': 1.0}]

    def scenario(name, obstacles):
        return {
            'name': name,
            'time_limit': 20.0,
            'vehicle': 'f1tenth',
            'start': {'x': 0.0, 'y': 0.0, 'yaw': 0.0},
            'goal': {'x': 2.5, 'y': 0.0, 'tolerance': 0.2},
            'world': {'obstacles': obstacles},
        }

    return Suite('mine', 'builtin', (scenario('open', walls), scenario('closed', blocked)))


@pytest.mark.parametrize('jobs', [1, 2])
def test_the_oracle_judges_every_planned_scenario_through_its_cache(tmp_path, jobs):
    plan = plan_episodes([tiny_suite()], ['vphmpc', 'dwa'], 0, tmp_path)
    params = OracleParams(yaw_bins=36, refine=False, max_expansions=20_000)
    verdicts = verdicts_of(judge_plan(plan, params, tmp_path / 'cache', jobs))
    assert set(verdicts) == {('mine', 'open'), ('mine', 'closed')}
    # open: straight ahead until the front edge (0.455 m ahead of base_link) is within 0.2 m of x = 2.5
    assert verdicts[('mine', 'open')][0] == 'yes'
    assert verdicts[('mine', 'open')][1] == pytest.approx(2.5 - 0.2 - 0.455, abs=0.03)
    assert verdicts[('mine', 'closed')][0] == 'no'
    assert oracle_spec(plan[0], verdicts).feasible == 'yes' and oracle_spec(plan[2], verdicts).feasible == 'no'
    assert len(list((tmp_path / 'cache').rglob('*.json'))) == 2
    results = judge_plan(plan, params, tmp_path / 'cache', jobs)
    assert all(r.cached for r in results.values())
    again = verdicts_of(results)  # from the cache: the same verdicts
    assert {k: v[0] for k, v in again.items()} == {k: v[0] for k, v in verdicts.items()}
    assert again[('mine', 'open')][1] == verdicts[('mine', 'open')][1] and math.isnan(again[('mine', 'closed')][1])


def test_oracle_options():
    args = build_parser().parse_args(['--suite', 'smoke', '--out', 'x'])
    assert args.oracle and args.oracle_expansions == OracleParams().max_expansions and args.oracle_seconds == 0.0
    args = build_parser().parse_args(['--suite', 'smoke', '--out', 'x', '--no-oracle', '--oracle-expansions', '9'])
    assert not args.oracle and args.oracle_expansions == 9 and args.oracle_margin == 0.0


# --- aggregation and summary -----------------------------------------------------------------------------------


def hand_rows():
    """vphmpc: 2 reached, 1 collision, 1 error; dwa: 1 timeout. Values chosen for easy hand sums. The oracle found
    scenarios a, b and d feasible, c not."""
    return [
        row(
            'vphmpc',
            'reached',
            family='forest',
            scenario='a',
            time=10.0,
            path_length_ratio=1.2,
            min_clearance=0.5,
            rms_delta_steering_deg=1.0,
            rate_limit_violations=0,
            latency_p99_ms=2.0,
            missed_deadlines=0,
            feasible='yes',
            reversing_share=0.1,
            recoveries=1,
            rms_delta_steering_forward_deg=0.5,
            steering_travel_deg=100.0,
            steering_travel_forward_deg=50.0,
            reversing_steps=10,
        ),
        row(
            'vphmpc',
            'reached',
            family='gap',
            scenario='b',
            time=20.0,
            path_length_ratio=1.4,
            min_clearance=0.3,
            rms_delta_steering_deg=3.0,
            rate_limit_violations=2,
            latency_p99_ms=4.0,
            missed_deadlines=1,
            feasible='yes',
            reversing_share=0.3,
            recoveries=3,
            rms_delta_steering_forward_deg=1.5,
            steering_travel_deg=300.0,
            steering_travel_forward_deg=150.0,
            reversing_steps=30,
        ),
        row(
            'vphmpc',
            'collision',
            family='gap',
            scenario='c',
            time=5.0,
            path_length_ratio=0.4,
            min_clearance=0.0,
            rms_delta_steering_deg=2.0,
            rate_limit_violations=1,
            latency_p99_ms=3.0,
            missed_deadlines=0,
            feasible='no',
            reversing_share=0.2,
            recoveries=2,
            rms_delta_steering_forward_deg=1.0,
            steering_travel_deg=200.0,
            steering_travel_forward_deg=100.0,
            reversing_steps=20,
        ),
        row('vphmpc', 'error', family='forest', scenario='d', error='runner exit code 2: boom', feasible='yes'),
        row(
            'dwa',
            'timeout',
            family='forest',
            scenario='a',
            time=30.0,
            min_clearance=math.inf,
            rms_delta_steering_deg=0.5,
            rate_limit_violations=0,
            latency_p99_ms=9.0,
            missed_deadlines=0,
            feasible='yes',
            reversing_share=0.0,
            recoveries=0,
            rms_delta_steering_forward_deg=0.4,
            steering_travel_deg=50.0,
            steering_travel_forward_deg=25.0,
            reversing_steps=0,
        ),
    ]


def test_aggregate_by_hand():
    vphmpc, dwa = aggregate(hand_rows())
    assert (vphmpc.controller, vphmpc.episodes, vphmpc.reached, vphmpc.collision, vphmpc.timeout, vphmpc.error) == (
        'vphmpc',
        4,
        2,
        1,
        0,
        1,
    )
    assert vphmpc.success_rate == 0.5 and vphmpc.rate(vphmpc.error) == 0.25
    # time and ratio over the reached episodes only: (10 + 20) / 2, (1.2 + 1.4) / 2
    assert (vphmpc.time_mean, vphmpc.time_median) == (15.0, 15.0)
    assert vphmpc.ratio_mean == pytest.approx(1.3)
    # the others over the three that ran: clearance {0.5, 0.3, 0.0}, RMS {1, 3, 2}, violations 0 + 2 + 1
    assert (vphmpc.clearance_min, vphmpc.clearance_median) == (0.0, 0.3)
    assert vphmpc.rms_delta_steering_mean == pytest.approx(2.0)
    assert vphmpc.rate_limit_violations == 3 and vphmpc.missed_deadlines == 1
    assert (vphmpc.latency_p99_median, vphmpc.latency_p99_max) == (3.0, 4.0)
    assert math.isnan(vphmpc.barn_score_mean)
    # over the feasible scenarios a, b, d: 2 reached of 3 (the collision in c does not count there)
    assert (vphmpc.feasible_episodes, vphmpc.feasible_reached) == (3, 2)
    assert vphmpc.feasible_success_rate == pytest.approx(2 / 3)
    # reversing over the three that ran: shares {0.1, 0.3, 0.2}, recoveries {1, 3, 2}
    assert vphmpc.reversing_share_mean == pytest.approx(0.2) and vphmpc.recoveries_mean == pytest.approx(2.0)
    # forward RMS {0.5, 1.5, 1.0}, travel {100, 300, 200} (forward: half), reversing steps {10, 30, 20}
    assert vphmpc.rms_delta_steering_forward_mean == pytest.approx(1.0)
    assert vphmpc.steering_travel_mean == pytest.approx(200.0)
    assert vphmpc.steering_travel_forward_mean == pytest.approx(100.0)
    assert vphmpc.reversing_steps_mean == pytest.approx(20.0)
    # dwa: nothing reached, so no time; a clearance of inf stays inf
    assert dwa.timeout == 1 and math.isnan(dwa.time_mean) and dwa.clearance_min == math.inf
    assert dwa.feasible_success_rate == 0.0


def test_family_success_counts():
    table = family_success(hand_rows())
    assert table[('builtin', 'forest')] == {'vphmpc': (1, 2), 'dwa': (0, 1)}
    assert table[('builtin', 'gap')] == {'vphmpc': (1, 2)}


INFO = RunInfo(
    command='vphmpc-bench --suite x',
    commit='abc123',
    date='2025-01-01T00:00:00+00:00',
    jobs=2,
    cpus=2,
    wall_time=90.0,
    ran=5,
    skipped=0,
)


def test_summary_holds_the_numbers_and_the_replay_commands():
    text = summary_markdown(hand_rows(), INFO)
    assert '`abc123`' in text and '`vphmpc-bench --suite x`' in text
    # controller, episodes, success, success over feasible, collision, timeout, stuck, error, time, ratio,
    # clearance, RMS, violations, latency, reversing share / recoveries, forward RMS, travel all / forward,
    # reversing steps
    assert (
        '| vphmpc | 4 | 0.50 | 0.67 of 3 | 0.25 | 0.00 | 0.00 | 0.25 | 15.0 / 15.0 | 1.30 / 1.30 | 0.00 / 0.30 | '
        '2.000 | 3 | 3.00 / 4.00 | 0.20 / 2.00 | 1.000 | 200.0 / 100.0 | 20.0 |'
    ) in text
    assert (
        '| dwa | 1 | 0.00 | 0.00 of 1 | 0.00 | 1.00 | 0.00 | 0.00 | - | - | inf / inf | 0.500 | 0 | 9.00 / 9.00 | '
        '0.00 / 0.00 | 0.400 | 50.0 / 25.0 | 0.0 |'
    ) in text
    header = next(line for line in text.splitlines() if line.startswith('| controller | episodes |'))
    assert header.count('|') == 19  # 18 columns: no cell holds a bare '|'
    assert '3 of 4 scenarios feasible, 1 infeasible, 0 unknown' in text
    assert '| forest | 1/2 | 0/1 |' in text and '| gap | 1/2 | - |' in text
    assert 'BARN' not in text
    assert 'did not reach the goal (3)' in text
    assert '`vphmpc-run --scenario scenarios/builtin/c.yaml --controller vphmpc --seed 0 --record bag`' in text


def test_barn_summary_compares_with_the_published_dwa():
    rows = [
        row('vphmpc', 'reached', suite='barn', family='barn', scenario='barn_1', time=10.0, barn_score=0.25),
        row('vphmpc', 'collision', suite='barn', family='barn', scenario='barn_2', time=3.0, barn_score=0.0),
    ]
    text = summary_markdown(rows, INFO)
    assert f'| {PUBLISHED_DWA["success"]:.2f} | {PUBLISHED_DWA["collision"]:.3f} |' in text
    assert '0.169' in text
    # success 1/2, collision 1/2, timeout 0, mean score (0.25 + 0) / 2, mean time of the reached one
    assert '| vphmpc | 0.50 | 0.500 | 0.000 | 0.125 | 10.0 |' in text


def test_figures_are_written(tmp_path):
    paths = write_figures(hand_rows(), tmp_path)
    assert [p.name for p in paths] == list(FIGURE_FILES)
    assert all(p.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' for p in paths)


# --- suites ------------------------------------------------------------------------------------------------------


def test_spread_picks_evenly_and_always_the_first():
    assert spread(250, 10) == [0, 25, 50, 75, 100, 125, 150, 175, 200, 225]
    assert spread(7, 3) == [0, 2, 4]
    assert spread(5, None) == spread(5, 9) == [0, 1, 2, 3, 4]


def test_suite_folders_are_detected_by_their_files(tmp_path):
    barn, mrpb, other = tmp_path / 'mybarn', tmp_path / 'mymrpb', tmp_path / 'other'
    for folder in (barn, mrpb, other):
        folder.mkdir()
    (barn / 'barn_3.json').write_text('{}')
    (mrpb / 'tests.json').write_text('[]')
    (other / 'notes.txt').write_text('')
    assert detect_format(barn) == 'barn' and detect_format(mrpb) == 'mrpb'
    with pytest.raises(BenchmarkDataError, match='neither BARN format'):
        detect_format(other)
    with pytest.raises(BenchmarkDataError, match='not a suite name'):
        detect_format(tmp_path / 'missing')


def test_a_barn_folder_loads_like_the_data_set(tmp_path):
    folder = tmp_path / 'my_worlds'
    folder.mkdir()
    for index in (5, 1, 3):
        shutil.copy(DATA / 'barn' / f'barn_{index}.json', folder)
    suite = folder_suite(folder, limit=2)
    assert (suite.label, suite.kind) == ('my_worlds', 'barn')
    assert [s['name'] for s in suite.scenarios] == ['barn_1', 'barn_3']  # by world index, spread
    expected = json.loads((folder / 'barn_1.json').read_text())
    first = suite.scenarios[0]
    assert first['benchmark']['reference_path_length'] == expected['optimal_path_length']
    assert first['vehicle'] == 'f1tenth' and first['time_limit'] == expected['time_limit']


def test_an_mrpb_folder_loads_like_the_data_set(tmp_path):
    folder = tmp_path / 'my_tests'
    shutil.copytree(DATA / 'mrpb' / 'room02', folder / 'room02')
    entries = [e for e in json.loads((DATA / 'mrpb' / 'tests.json').read_text()) if e['scene'] == 'room02']
    (folder / 'tests.json').write_text(json.dumps(entries))
    suite = folder_suite(folder, limit=1)
    assert (suite.label, suite.kind) == ('my_tests', 'mrpb')
    (scenario,) = suite.scenarios
    assert scenario['name'] == entries[0]['name'] and scenario['benchmark']['family'] == 'room02'
    assert scenario['start']['x'] == entries[0]['start']['x']
    assert scenario['world']['map'] == str((folder / 'room02' / 'map.yaml').resolve())
    # L* is at least the straight line from start to goal
    straight = math.hypot(
        entries[0]['goal']['x'] - entries[0]['start']['x'], entries[0]['goal']['y'] - entries[0]['start']['y']
    )
    assert scenario['benchmark']['reference_path_length'] >= straight


def test_builtin_suite_interleaves_families_so_a_limit_keeps_them_balanced():
    suite = builtin_suite(seed=0, limit=3, families=('wall_gap', 'u_dead_end'))
    assert [s['benchmark']['family'] for s in suite.scenarios] == ['wall_gap', 'u_dead_end', 'wall_gap']
    assert all(s['benchmark']['reference_path_length'] > 0 for s in suite.scenarios)


def test_plan_is_scenario_major_and_writes_loadable_scenarios(tmp_path):
    suite = builtin_suite(seed=0, limit=2, families=('wall_gap', 'u_dead_end'))
    plan = plan_episodes([suite, suite], ['vphmpc', 'dwa'], seed=4, out=tmp_path)  # the suite twice: once
    assert [(s.scenario, s.controller) for s in plan] == [
        (suite.scenarios[0]['name'], 'vphmpc'),
        (suite.scenarios[0]['name'], 'dwa'),
        (suite.scenarios[1]['name'], 'vphmpc'),
        (suite.scenarios[1]['name'], 'dwa'),
    ]
    first = plan[0]
    assert first.seed == 4 and first.suite == 'builtin' and first.family == 'wall_gap'
    assert first.reference_path_length == suite.scenarios[0]['benchmark']['reference_path_length']
    loaded = load_scenario(first.scenario_file)  # the simulator reads it (no benchmark entry)
    assert loaded.name == first.scenario and loaded.time_limit == first.time_limit


def test_plan_without_reference_gives_nan(tmp_path):
    scenario = {
        'name': 'x y',
        'time_limit': 5.0,
        'vehicle': 'manta',
        'start': {'x': 0, 'y': 0, 'yaw': 0},
        'goal': {'x': 3, 'y': 0, 'tolerance': 1},
        'world': {},
    }
    assert safe_name('x y') == 'x_y'
    (plan,) = plan_episodes([Suite('mine', 'builtin', (scenario,))], ['vphmpc'], 0, tmp_path)
    assert math.isnan(plan.reference_path_length) and plan.scenario_file.endswith('mine/x_y.yaml')


# --- command line and progress -----------------------------------------------------------------------------------


def test_controllers_are_checked():
    assert parse_controllers('vphmpc, dwa,vphmpc') == ['vphmpc', 'dwa']
    with pytest.raises(ValueError, match="'pid'"):
        parse_controllers('vphmpc,pid')
    args = build_parser().parse_args(['--suite', 'smoke', '--suite', 'barn', '--out', 'x'])
    assert args.suite == ['smoke', 'barn'] and args.controllers == ['vphmpc', 'paper', 'vph_only', 'ftg', 'dwa']


def test_progress_line_and_eta():
    assert format_duration(65) == '1:05' and format_duration(3725) == '1:02:05' and format_duration(math.nan) == '?'
    # 2 of 8 done in 60 s: 30 s each (parallelism included), 6 left -> 180 s
    assert estimate_remaining(2, 8, 60.0) == 180.0
    assert math.isnan(estimate_remaining(0, 8, 10.0))
    line = format_progress(2, 8, 60.0, running=2, width=8)
    assert line == '[##......] 2/8  25%  elapsed 1:00  ETA 3:00  (2 running)'


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def fake_runner(results: dict):
    """A command builder standing in for vphmpc-run: per scenario, write a JSON result and exit 0, or exit with
    the given code (a crash)."""

    def command(spec_, files):
        what = results[spec_.scenario]
        if isinstance(what, int):
            return [sys.executable, '-c', f'import sys; print("Fatal Python error: boom"); sys.exit({what})']
        return [sys.executable, '-c', f'import pathlib; pathlib.Path({str(files.result)!r}).write_text({what!r})']

    return command


def test_scheduler_survives_a_crashed_episode_and_writes_every_row(tmp_path):
    todo = [spec('ok1'), spec('crash'), spec('ok2')]
    results = {'ok1': json.dumps(RESULT), 'crash': 134, 'ok2': json.dumps({**RESULT, 'outcome': 'collision'})}
    stream = io.StringIO()
    rows: list[EpisodeRow] = []
    run_episodes(todo, tmp_path, 2, Progress(3, stream, FakeClock()), rows, command=fake_runner(results))
    by_name = {r.scenario: r for r in rows}
    assert by_name['ok1'].outcome == 'reached' and by_name['ok2'].outcome == 'collision'
    assert by_name['crash'].outcome == 'error'
    assert by_name['crash'].error == 'runner exit code 134: Fatal Python error: boom'
    assert sorted(r.scenario for r in read_rows(tmp_path / 'results.csv')) == ['crash', 'ok1', 'ok2']
    assert stream.getvalue().count('\n') == 6  # not a terminal: a line per episode and a progress line
    assert '3/3 100%' in stream.getvalue()
    assert (tmp_path / 'logs' / 'builtin' / 'crash__vphmpc__s0' / 'runner.log').read_text().startswith('Fatal')


def test_smoke_is_a_few_of_each_suite():
    from vphmpc_ros.bench.suites import SMOKE_BARN, SMOKE_BUILTIN, SMOKE_MRPB, smoke_suites

    builtin, barn, mrpb = smoke_suites(seed=0)
    assert [s.label for s in (builtin, barn, mrpb)] == ['builtin', 'barn', 'mrpb']
    assert [s['benchmark']['family'] for s in builtin.scenarios] == [family for family, _ in SMOKE_BUILTIN]
    assert [s['name'] for s in barn.scenarios] == list(SMOKE_BARN)
    assert [s['name'] for s in mrpb.scenarios] == list(SMOKE_MRPB)
    assert all(s['vehicle'] == 'f1tenth' for s in barn.scenarios + mrpb.scenarios)


def test_no_commit_outside_a_source_checkout(tmp_path):
    from vphmpc_ros.bench.cli import git_commit

    assert git_commit(tmp_path) == 'unknown'


def test_episode_command_runs_vphmpc_run_with_the_episode_files(tmp_path):
    from vphmpc_ros.bench.cli import episode_command, episode_timeout

    s = spec('barn_7', 'dwa', suite='my barn', kind='barn', seed=3)
    files = EpisodeFiles.of(s, tmp_path, record=True)
    assert files.result == tmp_path / 'episodes' / 'my_barn' / 'barn_7__dwa__s3.json'
    assert files.bag == tmp_path / 'bags' / 'my_barn' / 'barn_7__dwa__s3'
    cmd = episode_command(s, files)
    assert cmd[1:3] == ['-m', 'vphmpc_ros.apps.runner']
    args = dict(zip(cmd[3::2], cmd[4::2]))
    assert args == {
        '--scenario': '/nowhere/barn_7.yaml',
        '--controller': 'dwa',
        '--seed': '3',
        '--out': str(files.result),
        '--log-dir': str(files.logs),
        '--timeout': '150',
        '--record': str(files.bag),
    }
    assert episode_timeout(s) == 60.0 + 3.0 * 30.0  # 60 s plus 3 wall seconds per simulated second
    assert EpisodeFiles.of(s, tmp_path, record=False).bag is None


# --- parameter overrides of every episode ----------------------------------------------------------------------


def test_overrides_are_checked_passed_to_every_runner_and_described(tmp_path):
    from vphmpc_ros.bench.cli import Overrides, episode_command

    params = tmp_path / 'vph.yaml'
    params.write_text('vph_node:\n  ros__parameters:\n    k_previous: 0.5\n')
    overrides = Overrides.of(['mpc_node:q_heading=4.0'], [f'vph_node={params}'])
    cmd = episode_command(spec(), EpisodeFiles.of(spec(), tmp_path, record=False), overrides.arguments())
    assert cmd[-4:] == ['--params-file', f'vph_node={params}', '--param', 'mpc_node:q_heading=4.0']
    digest = hashlib.sha256(params.read_bytes()).hexdigest()
    assert overrides.describe() == f'`mpc_node:q_heading=4.0`, `vph_node={params}` (sha256 {digest[:12]})'
    assert Overrides().describe() == 'none (the config files)'
    with pytest.raises(ValueError, match="unknown node 'vhp_node'"):
        Overrides.of(['vhp_node:k1=2.0'], [])
    with pytest.raises(ValueError, match='has no parameters for mpc_node'):
        Overrides.of([], [f'mpc_node={params}'])


def test_one_output_folder_holds_one_parameter_set(tmp_path):
    from vphmpc_ros.bench.cli import Overrides, check_same_overrides

    first, second = Overrides.of(['vph_node:k_previous=0.5'], []), Overrides.of(['vph_node:k_previous=1.0'], [])
    dry = tmp_path / 'dry'
    dry.mkdir()
    check_same_overrides(dry, first, record=False)
    assert not (dry / 'parameters.json').exists()  # a dry run records nothing
    check_same_overrides(tmp_path, first)
    assert json.loads((tmp_path / 'parameters.json').read_text())['params'] == ['vph_node:k_previous=0.5']
    check_same_overrides(tmp_path, first)  # resuming with the same set
    with pytest.raises(ValueError, match='holds results of other parameter overrides'):
        check_same_overrides(tmp_path, second)
    older = tmp_path / 'older'  # rows of a run before parameters.json existed: the config files' parameters
    older.mkdir()
    (older / 'results.csv').write_text('')
    with pytest.raises(ValueError, match='holds results without parameter overrides'):
        check_same_overrides(older, first)


def test_a_rejected_configuration_stops_the_bench_without_a_row(tmp_path):
    from vphmpc_ros.bench.cli import ConfigurationRejectedError

    message = "vphmpc-run: invalid configuration of vph_node: parameter 'k9': not a parameter of vph_node"

    def command(spec_, files):
        return [sys.executable, '-c', f'import sys; print({message!r}); sys.exit(2)']

    rows: list[EpisodeRow] = []
    with pytest.raises(ConfigurationRejectedError, match="parameter 'k9'"):
        run_episodes(
            [spec('a'), spec('b')], tmp_path, 1, Progress(2, io.StringIO(), FakeClock()), rows, command=command
        )
    assert rows == [] and not (tmp_path / 'results.csv').exists()


def test_a_bad_param_stops_the_bench_before_anything_runs(tmp_path, capsys):
    from vphmpc_ros.bench.cli import main

    out = tmp_path / 'out'
    assert main(['--suite', 'smoke', '--out', str(out), '--param', 'vph_node:k1']) == 2
    assert 'expected NODE:NAME=VALUE' in capsys.readouterr().err
    assert not out.exists()


# --- long-lived stacks (fake workers: a stdin loop in plain Python) -----------------------------------------------

FAKE_WORKER = r"""
import json, pathlib, sys
plan = json.loads(sys.argv[1])  # scenario -> result JSON text, or an exit code (a crash)
print('worker up', flush=True)
for line in sys.stdin:
    request = json.loads(line)
    name = pathlib.Path(request['scenario']).stem
    what = plan[name]
    if isinstance(what, int):
        print(f'Fatal Python error: boom in {name}', flush=True)
        sys.exit(what)
    pathlib.Path(request['out']).write_text(what)
    print(f'served {name}', flush=True)
"""


def fake_workers(plan: dict):
    """A worker builder standing in for bench/worker.py: each episode's result from ``plan``, or a crash."""
    started: list[str] = []

    def command(controller, log_dir):
        started.append(controller)
        return [sys.executable, '-c', FAKE_WORKER, json.dumps(plan)]

    return command, started


def test_stacks_serve_many_episodes_and_a_crash_costs_one_row_and_a_fresh_stack(tmp_path):
    from vphmpc_ros.bench.cli import run_on_stacks

    plan = {
        'a': json.dumps(RESULT),
        'b': 1,  # the stack dies during b
        'c': json.dumps({**RESULT, 'outcome': 'collision'}),
        'd': json.dumps(RESULT),
    }
    command, started = fake_workers(plan)
    rows: list[EpisodeRow] = []
    todo = [spec(n) for n in 'abcd']
    run_on_stacks(todo, tmp_path, 1, Progress(4, io.StringIO(), FakeClock()), rows, command=command)
    by_name = {r.scenario: r for r in rows}
    assert [r.scenario for r in rows] == ['a', 'b', 'c', 'd']  # one job: in order
    assert by_name['a'].outcome == 'reached' and by_name['c'].outcome == 'collision'
    assert by_name['b'].outcome == 'error'
    assert by_name['b'].error == 'stack exited with code 1: Fatal Python error: boom in b'
    assert started == ['vphmpc', 'vphmpc']  # a, b on the first stack; c, d on the fresh one
    assert sorted(r.scenario for r in read_rows(tmp_path / 'results.csv')) == ['a', 'b', 'c', 'd']
    stack_logs = (tmp_path / 'logs' / 'builtin' / 'd__vphmpc__s0' / 'stack_logs.txt').read_text().strip()
    assert Path(stack_logs).name == 'job0_1_vphmpc' and (Path(stack_logs) / 'worker.log').is_file()


def test_a_stack_keeps_its_controller_while_the_queue_has_episodes_of_it(tmp_path):
    from vphmpc_ros.bench.cli import run_on_stacks

    plan = {n: json.dumps(RESULT) for n in 'abc'}
    command, started = fake_workers(plan)
    rows: list[EpisodeRow] = []
    # scenario-major plan: a x (vphmpc, dwa), b x (...), c x (...); one job
    todo = [spec(n, c) for n in 'abc' for c in ('vphmpc', 'dwa')]
    run_on_stacks(todo, tmp_path, 1, Progress(6, io.StringIO(), FakeClock()), rows, command=command)
    assert [(r.scenario, r.controller) for r in rows] == [
        ('a', 'vphmpc'),
        ('b', 'vphmpc'),
        ('c', 'vphmpc'),
        ('a', 'dwa'),
        ('b', 'dwa'),
        ('c', 'dwa'),
    ]
    assert started == ['vphmpc', 'dwa']  # one stack per controller, not one per switch


def test_an_error_result_retires_its_stack_before_the_next_episode(tmp_path):
    from vphmpc_ros.bench.cli import run_on_stacks

    # the real worker writes an error result, then stops its stack and exits: the next episode needs a new one
    plan = {'a': json.dumps({**RESULT, 'outcome': 'error', 'error': 'wall-clock timeout after 60 s'})}
    plan['b'] = json.dumps(RESULT)
    command, started = fake_workers(plan)
    rows: list[EpisodeRow] = []
    run_on_stacks([spec('a'), spec('b')], tmp_path, 1, Progress(2, io.StringIO(), FakeClock()), rows, command=command)
    assert [(r.scenario, r.outcome) for r in rows] == [('a', 'error'), ('b', 'reached')]
    assert rows[0].error == 'wall-clock timeout after 60 s'
    assert started == ['vphmpc', 'vphmpc']


def test_the_episode_request_names_the_episode_files(tmp_path):
    from vphmpc_ros.bench.cli import episode_request, episode_timeout

    s = spec('barn_7')
    files = EpisodeFiles.of(s, tmp_path, record=False)
    assert json.loads(episode_request(s, files)) == {
        'scenario': '/nowhere/barn_7.yaml',
        'seed': 0,
        'timeout': episode_timeout(s),
        'out': str(files.result),
        'logs': str(files.logs),
    }


def test_fresh_processes_and_layout_options():
    args = build_parser().parse_args(['--suite', 'smoke', '--out', 'x'])
    assert not args.fresh_processes and args.layout == 'one-process'
    args = build_parser().parse_args(['--suite', 'smoke', '--out', 'x', '--fresh-processes', '--layout', 'processes'])
    assert args.fresh_processes and args.layout == 'processes'
