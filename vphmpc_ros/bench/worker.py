"""One long-lived stack of ``vphmpc-bench``: the episodes it reads on stdin, one after another, on one stack.

    python -m vphmpc_ros.bench.worker --controller vphmpc [--layout one-process] --log-dir DIR \
        [--param NODE:NAME=VALUE ...] [--params-file NODE=FILE ...]

Each line of stdin is one episode, a JSON object: ``scenario`` (a YAML path), ``seed``, ``timeout`` (the wall-clock
limit [s]), ``out`` (where its result goes: the JSON of :class:`~vphmpc_ros.apps.runner.EpisodeResult`, as
``vphmpc-run --out`` writes it, written atomically once the episode is over) and ``logs`` (its folder: the
simulator's result file of the episode, ``sim_result.json``, goes there). The first episode starts the stack
(:class:`~vphmpc_ros.apps.runner.StackSession`, in its own reserved DDS domain), each later one is begun on it by
sim_node's parameters; the stack's node logs are in ``DIR``. A scenario of another vehicle restarts the stack (the
vehicle is fixed at a node's start).

After an episode that ended in an error (a node died, a wall-clock timeout, a stack that could not start or begin
the episode) the worker writes that result, stops its stack and exits with code 3: the bench starts a fresh stack
for the next episode. Exit code 0 at the end of stdin, 130 after SIGINT or SIGTERM (the stack stopped first).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
from pathlib import Path

from vphmpc_ros.apps.runner import (
    LAYOUTS,
    EpisodeConfig,
    EpisodeResult,
    RunnerError,
    StackSession,
    overrides_from_args,
    resolve_config,
    scenario_vehicle,
)
from vphmpc_ros.core.registry import CONTROLLER_NAMES

EXIT_DONE, EXIT_RESTART, EXIT_INTERRUPTED = 0, 3, 130


def write_atomically(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file, so that a reader sees all of it or nothing."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + '.tmp')
    tmp.write_text(text)
    os.replace(tmp, path)


def build_parser() -> argparse.ArgumentParser:
    """The command line (module docstring)."""
    p = argparse.ArgumentParser(prog='python -m vphmpc_ros.bench.worker', description=__doc__.split('\n\n')[0])
    p.add_argument('--controller', required=True, choices=CONTROLLER_NAMES)
    p.add_argument('--layout', default='one-process', choices=LAYOUTS)
    p.add_argument('--log-dir', required=True, help="the stack's node logs")
    p.add_argument('--param', action='append', default=[], metavar='NODE:NAME=VALUE', help="as vphmpc-run's")
    p.add_argument('--params-file', action='append', default=[], metavar='NODE=FILE', help="as vphmpc-run's")
    return p


class Worker:
    """The episodes of one worker process on its stack (module docstring)."""

    def __init__(
        self,
        controller: str,
        layout: str,
        log_dir: Path,
        params: dict[str, dict[str, str]] | None = None,
        params_files: dict[str, list[str]] | None = None,
    ) -> None:
        self.controller = controller
        self.layout = layout
        self.log_dir = log_dir
        self.params = params or {}  # the parameter overrides of every episode (EpisodeConfig.params)
        self.params_files = params_files or {}
        self.session: StackSession | None = None
        self.interrupted: list[int] = []

    def episode(self, request: dict) -> EpisodeResult:
        """Run the episode of ``request`` (module docstring) and return its result; ``error`` in the result means
        the stack is to be restarted.
        """
        cfg = EpisodeConfig(
            scenario=str(request['scenario']),
            controller=self.controller,
            seed=int(request['seed']),
            wall_timeout=float(request['timeout']),
            log_dir=str(self.log_dir),
            layout=self.layout,
            params=self.params,
            params_files=self.params_files,
        )
        result = EpisodeResult(cfg.scenario, self.controller, '', cfg.seed, 'error')
        try:
            cfg = resolve_config(cfg)
            if self.session is not None and self.session.vehicle_spec != scenario_vehicle(cfg.scenario):
                self.close()
            if self.session is None:
                self.session = StackSession(cfg, self.interrupted)
            sim_result = Path(request['logs']) / 'sim_result.json'
            sim_result.parent.mkdir(parents=True, exist_ok=True)
            result = self.session.run(cfg.scenario, cfg.seed, sim_result, cfg.wall_timeout)
        except RunnerError as exc:
            result.error = str(exc)
        if result.error and self.session is not None:
            session, self.session = self.session, None
            session.close()
            session.complete(result)  # what the simulator wrote when it stopped
        return result

    def close(self) -> None:
        """Stop the stack (if one runs)."""
        if self.session is not None:
            self.session.close()
            self.session = None


def main(argv: list[str] | None = None) -> int:
    """Entry point (module docstring)."""
    args = build_parser().parse_args(argv)
    try:
        params, params_files = overrides_from_args(args.param, args.params_file)
    except RunnerError as exc:
        print(f'worker: {exc}', file=sys.stderr)
        return 2
    worker = Worker(args.controller, args.layout, Path(args.log_dir), params, params_files)
    idle = [True]

    def on_signal(signum, _frame) -> None:
        worker.interrupted.append(signum)  # ends the episode being watched
        if idle[0]:
            raise KeyboardInterrupt

    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, on_signal)
    try:
        for line in sys.stdin:
            if not line.strip():
                continue
            idle[0] = False
            request = json.loads(line)
            result = worker.episode(request)
            if worker.interrupted:
                return EXIT_INTERRUPTED  # no result: the episode did not end
            write_atomically(Path(request['out']), result.to_json() + '\n')
            summary = f'{Path(result.scenario).stem}: {result.outcome} after {result.time:.2f} s sim'
            print(f'worker: {summary}' + (f' ({result.error})' if result.error else ''), flush=True)
            if result.error:
                return EXIT_RESTART
            idle[0] = True
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    finally:
        worker.close()
    return EXIT_DONE


if __name__ == '__main__':
    sys.exit(main())
