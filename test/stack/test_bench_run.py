"""vphmpc-bench end to end: two tiny scenarios in a BARN-format folder, two controllers, every episode a real
lock-step run of the stack over DDS (on long-lived stacks, and on fresh processes). The CSV and the summary hold
exactly those episodes; a run interrupted after its first episode resumes without redoing it; no process is left
behind; long-lived stacks give the rows of fresh processes."""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vphmpc_ros.bench.results import read_rows

pytestmark = pytest.mark.stack

CONTROLLERS = ('vphmpc', 'ftg')  # the MPC and a scan baseline: both kinds of mpc_node mode
# A wall of touching poles (radius 0.075 m, 0.15 m apart) across x = 2.5 m with one gap at y = 0.53 ... 2.43 m.
WALL = [[2.5, round(-3.0 + 0.15 * i, 3), 0.075] for i in range(24)] + [
    [2.5, round(2.5 + 0.15 * i, 3), 0.075] for i in range(17)
]
WORLDS = {  # BARN format: start/goal [m, rad], time limit [s], L [m]
    'barn_1': {
        'start': {'x': 0.0, 'y': 0.0, 'yaw': 0.0},
        'goal': {'x': 4.0, 'y': 0.0, 'tolerance': 0.5},
        'cylinders': [],
        'time_limit': 15.0,
        'optimal_path_length': 4.0,
        'source': 'empty field',
    },
    'barn_2': {
        'start': {'x': 0.0, 'y': 0.0, 'yaw': 0.0},
        'goal': {'x': 5.0, 'y': 0.0, 'tolerance': 0.5},
        'cylinders': WALL,
        'time_limit': 25.0,
        'optimal_path_length': 6.0,
        'source': 'wall with a gap',
    },
}


@pytest.fixture
def tiny_suite(tmp_path):
    folder = tmp_path / 'tiny'
    folder.mkdir()
    for name, world in WORLDS.items():
        (folder / f'{name}.json').write_text(json.dumps(world))
    return folder


def bench(suite: Path, out: Path, jobs: int, *extra: str) -> subprocess.Popen:
    argv = [
        sys.executable,
        '-m',
        'vphmpc_ros.bench.cli',
        '--suite',
        str(suite),
        '--controllers',
        ','.join(CONTROLLERS),
        '--jobs',
        str(jobs),
        '--out',
        str(out),
        *extra,
    ]
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def processes_mentioning(text: str) -> list[int]:
    """Live processes whose command line names ``text`` (the output folder: runners and their nodes)."""
    found = []
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit() and int(entry.name) != os.getpid():
            try:
                cmdline = (entry / 'cmdline').read_bytes().replace(b'\0', b' ').decode(errors='replace')
            except OSError:
                continue
            if text in cmdline:
                found.append(int(entry.name))
    return found


def rows_in(out: Path):
    path = out / 'results.csv'
    return read_rows(path) if path.exists() else []


def test_bench_runs_every_episode_once_and_resumes_after_an_interrupt(tiny_suite, tmp_path):
    out = tmp_path / 'out'
    # 1. one episode at a time; interrupted (SIGINT, as Ctrl-C) once the first row is in results.csv
    first = bench(tiny_suite, out, jobs=1)
    deadline = time.monotonic() + 60.0
    while not rows_in(out):
        assert first.poll() is None, first.communicate()
        assert time.monotonic() < deadline, 'no episode finished within 60 s'
        time.sleep(0.2)
    first.send_signal(signal.SIGINT)
    _, stderr = first.communicate(timeout=60.0)
    assert first.returncode == 130, stderr
    assert 'run the same command again to resume' in stderr
    assert processes_mentioning(str(out)) == []  # the running episode's runner and nodes are gone
    done = rows_in(out)
    assert len(done) == 1  # the interrupted episode left no row
    (finished,) = done
    finished_line = (out / 'results.csv').read_text().splitlines()[1]
    finished_json = out / 'episodes' / 'tiny' / f'{finished.scenario}__{finished.controller}__s0.json'
    stamp = finished_json.stat().st_mtime_ns

    # 2. the same command again: only the three missing episodes run
    second = bench(tiny_suite, out, jobs=2)
    _, stderr = second.communicate(timeout=120.0)
    assert second.returncode == 0, stderr
    assert '1 already in' in stderr and '3 to run' in stderr
    rows = rows_in(out)
    keys = sorted((r.suite, r.scenario, r.controller, r.seed) for r in rows)
    assert keys == sorted(('tiny', s, c, 0) for s in WORLDS for c in CONTROLLERS)  # exactly these, once each
    assert (out / 'results.csv').read_text().splitlines()[1] == finished_line  # the first row untouched
    assert finished_json.stat().st_mtime_ns == stamp  # and that episode not run again
    assert processes_mentioning(str(out)) == []

    # both tiny worlds are easy: the oracle finds them feasible, every controller reaches the goal without collision
    assert all(r.outcome == 'reached' for r in rows), [(r.scenario, r.controller, r.outcome, r.error) for r in rows]
    assert all(r.feasible == 'yes' and r.replay == '' for r in rows)
    for r in rows:
        assert r.family == 'barn' and r.reference_path_length == WORLDS[r.scenario]['optimal_path_length']
        assert r.path_length_ratio == pytest.approx(r.path_length / r.reference_path_length, rel=1e-5)
        assert 0.125 <= r.barn_score <= 0.5 and r.latency_p99_ms > 0.0

    summary = (out / 'summary.md').read_text()
    assert '## tiny (2 scenarios)' in summary
    for controller in CONTROLLERS:
        # episodes, success, success over the oracle-feasible scenarios, collision, timeout, stuck, error
        assert f'| {controller} | 2 | 1.00 | 1.00 of 2 | 0.00 | 0.00 | 0.00 | 0.00 |' in summary
    assert 'published ROS DWA' in summary and 'did not reach the goal (0)' in summary
    assert all(
        (out / name).stat().st_size > 0
        for name in ('success_per_family.png', 'time_distribution.png', 'path_length_ratio.png')
    )


TIMING_FIELDS = {'wall_time', 'latency_p99_ms'}  # wall-clock measurements: they differ from run to run


def test_long_lived_stacks_give_the_rows_of_fresh_processes(tiny_suite, tmp_path):
    """One stack per controller runs both worlds one after the other (one job): the second episode on a stack that
    ran the first must come out as on fresh processes, field for field (the wall-clock timings aside)."""
    outs = {}
    for mode, jobs, extra in (('stacks', 1, []), ('fresh', 2, ['--fresh-processes'])):
        outs[mode] = tmp_path / mode
        run = bench(tiny_suite, outs[mode], jobs, *extra)
        _, stderr = run.communicate(timeout=150.0)
        assert run.returncode == 0, stderr
    deadline = time.monotonic() + 10.0  # a process of the last episode may still be exiting
    while processes_mentioning(str(tmp_path)) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert processes_mentioning(str(tmp_path)) == []
    stacks = sorted(outs['stacks'].glob('logs/stacks/*'))
    assert [p.name for p in stacks] == ['job0_0_vphmpc', 'job0_1_ftg']  # one stack per controller, each kept

    def table(out):
        return {r.key: {k: v for k, v in dataclasses.asdict(r).items() if k not in TIMING_FIELDS} for r in rows_in(out)}

    long_lived, fresh = table(outs['stacks']), table(outs['fresh'])
    assert len(fresh) == 4 and long_lived == fresh
