"""Linters run as tests: ruff (pycodestyle, pyflakes, pep257 docstrings, import order, naming, format) and mypy."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_ruff_finds_nothing():
    result = subprocess.run(
        [sys.executable, '-m', 'ruff', 'check', '--no-cache', str(ROOT)], capture_output=True, text=True, cwd=ROOT
    )
    assert result.returncode == 0, result.stdout + result.stderr


def test_ruff_format_changes_nothing():
    result = subprocess.run(
        [sys.executable, '-m', 'ruff', 'format', '--check', '--no-cache', str(ROOT)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert result.returncode == 0, result.stdout + result.stderr


def test_mypy_finds_no_type_error():
    """The type check (setup.cfg [mypy]: vphmpc_ros and vphmpc_sim, mypy's default mode)."""
    result = subprocess.run(
        [sys.executable, '-m', 'mypy', '--no-incremental'], capture_output=True, text=True, cwd=ROOT, timeout=600
    )
    assert result.returncode == 0, result.stdout + result.stderr
