"""Benchmark figures (PNG, matplotlib Agg, no display): success per family, and the distributions of time and of
the path-length ratio over the reached episodes, per suite and controller.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from vphmpc_ros.bench.results import EpisodeRow
from vphmpc_ros.bench.summary import CONTROLLER_ORDER, family_success, ordered

FIGURE_FILES = ('success_per_family.png', 'time_distribution.png', 'path_length_ratio.png')
DPI = 120


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=DPI)
    return path


def success_per_family_figure(rows: list[EpisodeRow], path: Path) -> Path:
    """Grouped bars: the share of reached episodes per family (suite-prefixed outside the built-in suite when the
    family is not the suite itself), one bar
    per controller, with the episode count over each bar.
    """
    table = family_success(rows)
    controllers = ordered((r.controller for r in rows), CONTROLLER_ORDER)
    labels = [family if suite in ('builtin', family) else f'{suite}: {family}' for suite, family in table]
    fig = Figure(figsize=(max(6.0, 0.9 * len(labels) + 2.0), 4.5), layout='constrained')
    ax = fig.add_subplot()
    width = 0.8 / max(len(controllers), 1)
    x = np.arange(len(labels))
    for k, controller in enumerate(controllers):
        cells = [cells.get(controller, (0, 0)) for cells in table.values()]
        rates = [reached / total if total else 0.0 for reached, total in cells]
        bars = ax.bar(x + (k - 0.5 * (len(controllers) - 1)) * width, rates, width, label=controller)
        for bar, (_, total) in zip(bars, cells):
            ax.annotate(
                str(total),
                (bar.get_x() + 0.5 * bar.get_width(), bar.get_height()),
                ha='center',
                va='bottom',
                fontsize=6,
                xytext=(0, 1),
                textcoords='offset points',
            )
    ax.set_xticks(x, labels, rotation=30, ha='right')
    ax.set_ylim(0.0, 1.1)
    ax.set_ylabel('success rate (reached / episodes) [-]')
    ax.set_title('Success per scenario family (numbers: episodes)')
    ax.grid(axis='y', alpha=0.3)
    ax.legend(title='controller', fontsize=8, loc='upper left', bbox_to_anchor=(1.0, 1.0))
    return _save(fig, path)


def distribution_figure(rows: list[EpisodeRow], attribute: str, ylabel: str, title: str, path: Path) -> Path:
    """Box plots of ``attribute`` of the reached episodes: one panel per suite, one box per controller (with the
    episode count under it).
    """
    suites = ordered(r.suite for r in rows)
    controllers = ordered((r.controller for r in rows), CONTROLLER_ORDER)
    fig = Figure(figsize=(max(4.0, 3.2 * len(suites)), 4.0), layout='constrained')
    axes = fig.subplots(1, max(len(suites), 1), squeeze=False)[0]
    for ax, suite in zip(axes, suites):
        data = [
            [
                getattr(r, attribute)
                for r in rows
                if r.suite == suite
                and r.controller == c
                and r.outcome == 'reached'
                and math.isfinite(getattr(r, attribute))
            ]
            for c in controllers
        ]
        positions = [k for k, d in enumerate(data) if d]
        if positions:
            ax.boxplot([data[k] for k in positions], positions=positions, widths=0.6)
        ax.set_xticks(range(len(controllers)), [f'{c}\n(n={len(d)})' for c, d in zip(controllers, data)], fontsize=8)
        ax.set_xlim(-0.6, len(controllers) - 0.4)
        ax.set_title(suite)
        ax.set_ylabel(ylabel)
        ax.grid(axis='y', alpha=0.3)
    fig.suptitle(title)
    return _save(fig, path)


def write_figures(rows: list[EpisodeRow], out: Path) -> list[Path]:
    """The three figures of :data:`FIGURE_FILES` into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    return [
        success_per_family_figure(rows, out / FIGURE_FILES[0]),
        distribution_figure(
            rows, 'time', 'time to the goal [s]', 'Time of the reached episodes', out / FIGURE_FILES[1]
        ),
        distribution_figure(
            rows,
            'path_length_ratio',
            'path length / reference L* [-]',
            'Path-length ratio of the reached episodes',
            out / FIGURE_FILES[2],
        ),
    ]
