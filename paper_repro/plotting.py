"""The one plot style of the package, and saving as PNG + PDF."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from paper_repro.stats import mean_ci_over_runs, mean_t_interval

__all__ = ["MAZE_COLORS", "METHOD_COLORS", "band", "figure", "paired_bars", "save", "speedup_figure"]

METHOD_COLORS = {"traditional": "#4c72b0", "lazy": "#dd8452", "norep": "#55a868", "combined": "#c44e52"}
MAZE_COLORS = {"10x10": "#4c72b0", "15x15": "#dd8452", "20x20": "#55a868"}
METHOD_LABELS = {
    "traditional": "traditional",
    "lazy": "lazy learning",
    "norep": "no repetition",
    "combined": "proposed (both)",
}

plt.rcParams.update(
    {
        "figure.dpi": 110,
        "savefig.dpi": 150,
        "font.size": 9,
        "axes.titlesize": 10,
        "axes.spines.top": False,
        "axes.spines.right": False,
        "axes.grid": True,
        "grid.alpha": 0.3,
        "legend.frameon": False,
        "pdf.fonttype": 42,
        "svg.hashsalt": "paper_repro",
    }
)


def figure(ncols: int = 1, nrows: int = 1, width: float = 3.2, height: float = 2.6, **kw: Any):
    fig, axes = plt.subplots(nrows, ncols, figsize=(width * ncols, height * nrows), squeeze=False, **kw)
    return fig, axes


def band(ax: Any, curves: Sequence[np.ndarray], color: str, label: str, smooth: int = 1) -> None:
    """Mean ± 95 % t-interval over runs per index (runs of different lengths allowed)."""
    if smooth > 1:
        kernel = np.ones(smooth) / smooth
        curves = [
            np.convolve(np.asarray(c, float), kernel, mode="valid") if len(c) >= smooth else np.asarray(c)
            for c in curves
        ]
    mean, lo, hi = mean_ci_over_runs(list(curves))
    x = np.arange(1, len(mean) + 1)
    ax.plot(x, mean, color=color, lw=1.2, label=label)
    ax.fill_between(x, lo, hi, color=color, alpha=0.2, lw=0)


def save(fig: Any, stem: Path) -> list[Path]:
    """Write ``stem.png`` and ``stem.pdf`` (metadata without dates, so reruns diff cleanly)."""
    stem.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    paths = [stem.with_suffix(".png"), stem.with_suffix(".pdf")]
    fig.savefig(paths[0], metadata={"Software": None})
    fig.savefig(paths[1], metadata={"Creator": None, "Producer": None, "CreationDate": None})
    plt.close(fig)
    return paths


def paired_bars(ax: Any, mazes: Sequence[str], arms: dict[str, list[list[float]]], ylabel: str) -> None:
    """Per maze, one bar per arm (mean, 95 % t-interval) and the per-seed values as dots.
    ``arms[method][maze_index]`` is the per-seed list."""
    width = 0.8 / max(len(arms), 1)
    for j, (method, per_maze) in enumerate(arms.items()):
        for i, values in enumerate(per_maze):
            v = np.asarray(values, float)
            v = v[~np.isnan(v)]
            if v.size == 0:
                continue
            x = i + (j - (len(arms) - 1) / 2) * width
            mean, lo, hi = mean_t_interval(v)
            ax.bar(
                x,
                mean,
                width * 0.9,
                color=METHOD_COLORS.get(method, "gray"),
                label=METHOD_LABELS.get(method, method) if i == 0 else None,
                alpha=0.85,
            )
            if np.isfinite(lo):
                ax.errorbar(x, mean, yerr=[[mean - lo], [hi - mean]], color="k", lw=0.8, capsize=2)
            ax.plot(np.full(v.size, x), v, ".", color="k", ms=2, alpha=0.5)
    ax.set_xticks(range(len(mazes)), mazes)
    ax.set_ylabel(ylabel)
    ax.legend()


def speedup_figure(mazes: Sequence[str], columns: dict[str, dict[str, list[list[float]]]], title: str) -> Any:
    """Figs 6-8: time until solved and the updates behind it, per maze and arm (paired seeds).
    ``columns`` is :func:`paper_repro.comparisons.speedup_columns`'s output."""
    fig, axes = figure(2, 1, width=3.4, height=2.7)
    paired_bars(axes[0, 0], mazes, columns["time"], "wall s until solved")
    axes[0, 0].set_title(title)
    paired_bars(axes[0, 1], mazes, columns["updates"], "gradient updates until solved")
    axes[0, 1].set_title("the updates behind it")
    return fig
