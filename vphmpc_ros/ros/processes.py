"""Helpers for tests and tools that drive rclpy: spin until a condition, and node processes that are always reaped."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # rclpy loads only where a node spins: the runner starts its stack before it needs rclpy
    from rclpy.executors import Executor


def spin_until(executor: Executor, predicate: Callable[[], bool], timeout: float, what: str = 'condition') -> None:
    """Spin ``executor`` until ``predicate()`` holds; raise ``AssertionError`` naming ``what`` after
    ``timeout`` seconds of wall time.
    """
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out after {timeout:.1f} s waiting for {what}')
        executor.spin_once(timeout_sec=0.02)


class NodeProcess:
    """A child process (a node or a tool) in its own session, with its output captured to a log file."""

    def __init__(
        self, name: str, args: Sequence[str], env: dict[str, str], log_dir: Path, stdin_pipe: bool = False
    ) -> None:
        """Start ``args``; ``stdin_pipe``: its stdin is a pipe (:meth:`send`), else ``/dev/null``."""
        self.name = name
        self.log_path = Path(log_dir) / f'{name}.log'
        self._log = open(self.log_path, 'wb')  # noqa: SIM115 - closed in stop()
        self.popen = subprocess.Popen(
            list(args),
            env=env,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.PIPE if stdin_pipe else subprocess.DEVNULL,
            start_new_session=True,
        )

    @property
    def returncode(self) -> int | None:
        """Exit code, or None while running."""
        return self.popen.poll()

    def send(self, line: str) -> bool:
        """Write ``line`` and a newline to the process' stdin (``stdin_pipe``); False when it has closed it."""
        assert self.popen.stdin is not None, 'started without stdin_pipe'
        try:
            self.popen.stdin.write(line.encode() + b'\n')
            self.popen.stdin.flush()
        except (BrokenPipeError, ValueError):
            return False
        return True

    def log(self) -> str:
        """Everything the process printed so far."""
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors='replace')

    def stop(self, grace: float = 5.0) -> int:
        """SIGINT the process group, then SIGKILL after ``grace`` seconds; return the exit code."""
        if self.popen.poll() is None:
            _signal_group(self.popen.pid, signal.SIGINT)
            try:
                self.popen.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                _signal_group(self.popen.pid, signal.SIGKILL)
                self.popen.wait()
        # reap anything the child left in its group
        _signal_group(self.popen.pid, signal.SIGKILL)
        if self.popen.stdin is not None:
            with contextlib.suppress(OSError):
                self.popen.stdin.close()
        self._log.close()
        return self.popen.returncode


def _signal_group(pgid: int, sig: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(pgid, sig)


def python_module_command(module: str, *args: str) -> list[str]:
    """The command that runs ``python -m module args`` with this interpreter."""
    return [sys.executable, '-m', module, *args]
