"""Benchmark suites by name or folder -> scenario dicts, and the episode plan written to the output folder.

Suites (``vphmpc-bench --suite``):

- ``builtin``: the generated families of :mod:`vphmpc_ros.bench.generate` for ``--seed`` (manta vehicle),
  :data:`BUILTIN_PER_FAMILY` feasible scenarios per family, interleaved (the first of every family, then the second,
  ...), so that ``--limit K`` keeps ``K`` scenarios spread evenly over the families;
- ``barn``, ``mrpb``: the shared data sets (:func:`vphmpc_ros.bench.benchmarks_dir`), F1TENTH vehicle;
- ``smoke``: the small representative subset of ``make bench`` (:data:`SMOKE_BUILTIN`, :data:`SMOKE_BARN`,
  :data:`SMOKE_MRPB`): four built-in families, an easy and a harder BARN world and an MRPB test;
- a folder: BARN format when it holds ``barn_<i>.json`` files, MRPB format when it holds ``tests.json`` (with its
  scene folders); its rows carry the folder's name as suite label.

``--limit K`` keeps at most ``K`` scenarios per suite: the built-in suite generates ``ceil(K / families)`` per
family and keeps the first ``K`` of the interleaved order; a data set keeps ``K`` entries evenly spaced over its
order (BARN: by world index, which grows roughly with difficulty; MRPB: file order, grouped by scene), the first
entry always included.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import yaml

from vphmpc_ros.bench import BenchmarkDataError
from vphmpc_ros.bench.barn import barn_dir, barn_files, load_barn_world
from vphmpc_ros.bench.generate import FAMILIES, generate_family
from vphmpc_ros.bench.mrpb import mrpb_dir, mrpb_test_scenario
from vphmpc_ros.bench.results import BARN_KIND, SCENARIO_DIR, EpisodeSpec, safe_name
from vphmpc_ros.bench.scenarios import BENCHMARK_KEY, reference_length, sim_scenario

SUITE_NAMES = ('builtin', 'barn', 'mrpb', 'smoke')
BUILTIN_KIND, MRPB_KIND = 'builtin', 'mrpb'
BUILTIN_PER_FAMILY = 10  # feasible scenarios per built-in family without --limit

#: ``make bench`` (under 10 minutes with 2 jobs and the four controllers): four built-in families, as (family, k):
#: the k-th feasible scenario of the family for --seed (the wall gap of the middle width, 2.5 body widths), an easy and
#: a harder BARN world, and the shortest MRPB test.
SMOKE_BUILTIN: tuple[tuple[str, int], ...] = (
    ('forest_medium', 0),
    ('wall_gap', 1),
    ('corridor_turns', 0),
    ('u_dead_end', 0),
)
SMOKE_BARN: tuple[str, ...] = ('barn_10', 'barn_121')
SMOKE_MRPB: tuple[str, ...] = ('mrpb_room02_3',)


@dataclass(frozen=True)
class Suite:
    """The scenarios of one suite: its label (the rows' ``suite``), data format and scenario dicts in order."""

    label: str
    kind: str  # builtin | barn | mrpb
    scenarios: tuple[dict, ...]


def spread(count: int, limit: int | None) -> list[int]:
    """``limit`` indices evenly spaced over ``range(count)``, starting at 0 (all of them without a limit or when
    ``limit >= count``): ``floor(i * count / limit)`` for ``i < limit``.
    """
    if limit is None or limit >= count:
        return list(range(count))
    return [(i * count) // limit for i in range(limit)]


def builtin_suite(seed: int, limit: int | None = None, families: tuple[str, ...] = FAMILIES) -> Suite:
    """The generated suite for ``seed``: families interleaved, at most ``limit`` scenarios (see module docstring)."""
    per_family = BUILTIN_PER_FAMILY if limit is None else math.ceil(limit / len(families))
    generated = [generate_family(family, seed, per_family) for family in families]
    interleaved = [scenarios[k] for k in range(per_family) for scenarios in generated if k < len(scenarios)]
    return Suite('builtin', BUILTIN_KIND, tuple(interleaved if limit is None else interleaved[:limit]))


def detect_format(folder: str | Path) -> str:
    """The data format of a folder: ``barn`` (``barn_<i>.json`` files) or ``mrpb`` (``tests.json``).
    :class:`~vphmpc_ros.bench.BenchmarkDataError` for anything else.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise BenchmarkDataError(f'{folder}: not a suite name ({", ".join(SUITE_NAMES)}) nor a folder')
    if (folder / 'tests.json').is_file():
        return MRPB_KIND
    try:
        if barn_files(folder):
            return BARN_KIND
    except BenchmarkDataError:
        pass
    raise BenchmarkDataError(
        f'{folder}: neither BARN format (barn_<i>.json files) nor MRPB format (tests.json and scene folders)'
    )


def barn_suite(folder: str | Path, label: str, limit: int | None = None, names: tuple[str, ...] | None = None) -> Suite:
    """The BARN worlds of ``folder``: ``limit`` of them spread over the world indices, or those named."""
    files = barn_files(folder)
    if names is not None:
        by_name = {p.stem: p for p in files}
        missing = [n for n in names if n not in by_name]
        if missing:
            raise BenchmarkDataError(f'{folder}: no BARN world {missing[0]!r}')
        chosen = [by_name[n] for n in names]
    else:
        chosen = [files[i] for i in spread(len(files), limit)]
    return Suite(label, BARN_KIND, tuple(load_barn_world(p) for p in chosen))


def mrpb_suite(
    folder: str | Path,
    label: str,
    limit: int | None = None,
    names: tuple[str, ...] | None = None,
    global_path: float = 0.0,
) -> Suite:
    """The MRPB tests of ``folder/tests.json``: ``limit`` of them spread over the file, or those named; with
    ``global_path`` > 0 [m], following a global path (:func:`vphmpc_ros.bench.mrpb.with_global_path`).
    """
    folder = Path(folder)
    path = folder / 'tests.json'
    try:
        entries = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise BenchmarkDataError(f'{path}: cannot read MRPB tests: {exc}') from exc
    if not isinstance(entries, list):
        raise BenchmarkDataError(f'{path}: expected a JSON list of tests')
    if names is not None:
        index = {e.get('name'): i for i, e in enumerate(entries) if isinstance(e, dict)}
        missing = [n for n in names if n not in index]
        if missing:
            raise BenchmarkDataError(f'{path}: no MRPB test {missing[0]!r}')
        chosen = [index[n] for n in names]
    else:
        chosen = spread(len(entries), limit)
    scenarios = (mrpb_test_scenario(entries[i], folder, source=f'{path}[{i}]', global_path=global_path) for i in chosen)
    return Suite(label, MRPB_KIND, tuple(scenarios))


def folder_suite(folder: str | Path, limit: int | None = None) -> Suite:
    """A data folder in BARN or MRPB format, labelled with the folder's name."""
    folder = Path(folder).resolve()
    loader = barn_suite if detect_format(folder) == BARN_KIND else mrpb_suite
    return loader(folder, folder.name, limit)


def smoke_suites(seed: int, limit: int | None = None) -> list[Suite]:
    """The ``smoke`` selection (:data:`SMOKE_BUILTIN`, :data:`SMOKE_BARN`, :data:`SMOKE_MRPB`), as one suite per
    data set; ``limit`` caps each of them. A family with fewer feasible scenarios than asked gives its last one.
    """
    take = slice(None, limit)
    builtin = [generate_family(family, seed, k + 1)[-1] for family, k in SMOKE_BUILTIN[take]]
    return [
        Suite('builtin', BUILTIN_KIND, tuple(builtin)),
        barn_suite(barn_dir(), 'barn', names=SMOKE_BARN[take]),
        mrpb_suite(mrpb_dir(), 'mrpb', names=SMOKE_MRPB[take]),
    ]


def load_suites(
    names_or_dirs: list[str], seed: int, limit: int | None = None, mrpb_global_path: float = 0.0
) -> list[Suite]:
    """Each ``--suite`` argument -> its suites, in order (``smoke`` gives three). A name that is not a suite name
    is a folder; :class:`~vphmpc_ros.bench.BenchmarkDataError` naming it when it is neither. ``mrpb_global_path``
    [m]: the spacing of the global path's waypoints in the ``mrpb`` suite (0: the goal only).
    """
    suites: list[Suite] = []
    for item in names_or_dirs:
        if item == 'builtin':
            suites.append(builtin_suite(seed, limit))
        elif item == 'barn':
            suites.append(barn_suite(barn_dir(), 'barn', limit))
        elif item == 'mrpb':
            suites.append(mrpb_suite(mrpb_dir(), 'mrpb', limit, global_path=mrpb_global_path))
        elif item == 'smoke':
            suites.extend(smoke_suites(seed, limit))
        else:
            suites.append(folder_suite(item, limit))
    return suites


def write_scenario(scenario: dict, path: Path) -> Path:
    """The simulator's view of a benchmark scenario (:func:`~vphmpc_ros.bench.scenarios.sim_scenario`) as YAML
    (libyaml's emitter when there is one: a BARN world's 300 cylinders take a second in pure Python).
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    dumper = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)
    path.write_text(yaml.dump(sim_scenario(scenario), Dumper=dumper, sort_keys=False))
    return path


def plan_episodes(suites: list[Suite], controllers: list[str], seed: int, out: Path) -> list[EpisodeSpec]:
    """Every (scenario, controller) episode of ``suites``, scenario-major (all controllers of a scenario in a row,
    so a partial run still compares them), each scenario written to ``out/scenarios/<suite>/<name>.yaml``.
    Duplicates (the same suite and scenario twice) are planned once.
    """
    plan: list[EpisodeSpec] = []
    seen: set[tuple[str, str]] = set()
    for suite in suites:
        for scenario in suite.scenarios:
            name = str(scenario['name'])
            if (suite.label, name) in seen:
                continue
            seen.add((suite.label, name))
            path = write_scenario(scenario, out / SCENARIO_DIR / safe_name(suite.label) / f'{safe_name(name)}.yaml')
            reference = reference_length(scenario)
            family = str(scenario.get(BENCHMARK_KEY, {}).get('family', suite.kind))
            plan.extend(
                EpisodeSpec(
                    suite=suite.label,
                    kind=suite.kind,
                    family=family,
                    scenario=name,
                    controller=controller,
                    seed=seed,
                    scenario_file=str(path.resolve()),
                    reference_path_length=math.nan if reference is None else reference,
                    time_limit=float(scenario['time_limit']),
                )
                for controller in controllers
            )
    return plan
