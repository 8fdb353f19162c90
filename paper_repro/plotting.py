"""The one plot style of the package, and saving as PNG + PDF with the figure's source in the
metadata (:func:`save`, :data:`FIGURE_SOURCES`)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from paper_repro.stats.paired import mean_ci_over_runs

__all__ = [
    "CONTROL_COLORS",
    "CONTROL_LABELS",
    "FIGURE_SOURCES",
    "MAZE_COLORS",
    "METHOD_COLORS",
    "band",
    "caption",
    "compact_xticks",
    "describe_trace",
    "draw_maze",
    "draw_trace",
    "figure",
    "figure_source",
    "final_iqm_bars",
    "improvement_points",
    "iqm_panel",
    "km_panel",
    "layout",
    "maze_extent",
    "paired_bars",
    "read_source",
    "save",
    "text_problems",
    "time_until_solved_figure",
]

METHOD_COLORS = {"traditional": "#4c72b0", "lazy": "#dd8452", "norep": "#55a868", "combined": "#c44e52"}
#: the fixed-N control arms (experiments/controls.py), beside the methods
CONTROL_COLORS = {"matched": "#8172b3", "fixed6": "#937860", "fixed2": "#8c8c8c"}
#: what the control arms' short names mean, for legends
CONTROL_LABELS = {
    "matched": "fixed N matched to its mean interval",
    "fixed6": "fixed N = 6 (C2)",
    "fixed2": "fixed N = 2 (C1)",
}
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
        "pdf.fonttype": 3,  # matplotlib's default; Type 42 embedding costs about 0.7 s more per PDF
        "svg.hashsalt": "paper_repro",
    }
)


def caption(fig: Any, text: str, fontsize: float = 6.5) -> Any:
    """A note under the panels, wrapped to the figure's width; :func:`layout` keeps room for it."""
    import textwrap

    width_chars = int(fig.get_figwidth() * 72 / (0.56 * fontsize))
    note = fig.text(0.01, 0.01, textwrap.fill(text, width_chars), ha="left", va="bottom", fontsize=fontsize)
    note.set_gid("caption")
    return note


def layout(fig: Any) -> None:
    """``tight_layout`` that keeps room under the panels for the figure's :func:`caption`: what
    :func:`save` does before writing."""
    notes = [t for t in fig.texts if t.get_gid() == "caption"]
    bottom = 0.0
    if notes:
        renderer = fig.canvas.get_renderer()
        bottom = max(t.get_window_extent(renderer).y1 for t in notes) / fig.bbox.height + 0.01
    fig.tight_layout(rect=(0, bottom, 1, 1))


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


#: Where each committed figure (``figures/<stem>.png`` / ``.pdf``) comes from: the experiment script
#: that draws it and the committed summary its numbers are in. :func:`save` writes both into the
#: files' metadata, and REPRODUCE.md's caption of each figure is generated from that metadata.
FIGURE_SOURCES: dict[str, tuple[str, str]] = {
    **{
        stem: (f"experiments/{stem}.py", "expectations/full.json")
        for stem in (
            "fig1_repetition_example", "fig2_mazes", "fig3_network", "fig4_threshold_calibration",
            "fig5_step_sweep", "fig6_lazy", "fig7_norep", "fig8_combined", "fig9_stability",
            "controls", "cost_model", "cost_ratio", "policies",
        )
    },
    "aggregate": ("experiments/aggregate_metrics.py", "expectations/full.json"),
    "survival": ("experiments/survival_curves.py", "expectations/full.json"),
    "training_20x20": ("experiments/training_animation.py", "expectations/full.json"),
    "claims_forest": (
        "experiments/claims_forest.py",
        "expectations/full.json, expectations/powered.json, expectations/powered_b.json",
    ),
    "primary_forest": (
        "experiments/claims_forest.py",
        "expectations/full.json, expectations/powered.json, expectations/powered_b.json, "
        "expectations/powered_pooled.json",
    ),
    "primary_survival": ("experiments/primary_endpoints.py", "data/powered.csv.gz, data/powered_b.csv.gz"),
    "ablations": ("experiments/ablations.py", "expectations/ablations_full.json"),
    "ablations_quick": ("experiments/ablations.py", "expectations/ablations_quick.json"),
    **{
        stem: ("experiments/beyond_classic_control.py", "expectations/beyond_full.json")
        for stem in ("beyond_curves", "beyond_survival", "beyond_final")
    },
    **{
        stem: ("experiments/beyond_sb3.py", "expectations/beyond_sb3_full.json")
        for stem in ("beyond_sb3_curves", "beyond_sb3_survival", "beyond_sb3_final")
    },
}  # fmt: skip
#: the metadata keys :func:`save` writes (PNG text chunks; PDF info dictionary)
SOURCE_KEYS = ("Experiment", "Summary", "GitRevision")


def _repo_path(path: Path) -> str:
    """``path`` relative to the repository checkout (POSIX), or absolute outside it."""
    from paper_repro.core.paths import REPO_ROOT

    path = Path(path).resolve()
    try:
        return path.relative_to(REPO_ROOT).as_posix()
    except ValueError:
        return path.as_posix()


def figure_source(stem: Path, script: str | None = None, summary: str | None = None) -> dict[str, str]:
    """The metadata of a figure saved at ``stem``: the experiment script that draws it (the
    calling module under ``experiments/``, else :data:`FIGURE_SOURCES`), the summary it was drawn
    from (:data:`FIGURE_SOURCES` for the committed ``figures/``; elsewhere the calling context's
    ``<results>/summary.json``) and the git revision of the checkout."""
    import sys

    from paper_repro.core.paths import EXPERIMENTS, FIGURES
    from paper_repro.store.provenance import git_revision

    stem = Path(stem)
    known_script, known_summary = FIGURE_SOURCES.get(stem.name, (None, None))
    results_dir = None
    frame = sys._getframe(1)
    while frame is not None and (script is None or results_dir is None):
        path = Path(frame.f_code.co_filename)
        if script is None and path.suffix == ".py" and path.resolve().parent == EXPERIMENTS.resolve():
            script = _repo_path(path)
        for name in ("self", "ctx"):
            obj = frame.f_locals.get(name)
            if results_dir is None and hasattr(obj, "results_dir") and hasattr(obj, "figures_dir"):
                results_dir = Path(obj.results_dir)
        frame = frame.f_back
    if summary is None:
        committed = stem.parent.resolve() == FIGURES.resolve()
        if committed and known_summary:
            summary = known_summary
        elif results_dir is not None:
            summary = _repo_path(results_dir / "summary.json")
        else:
            summary = known_summary or "none"
    return {
        "Experiment": script or known_script or "unknown",
        "Summary": summary,
        "GitRevision": git_revision() or "unknown",
    }


def save(fig: Any, stem: Path, *, script: str | None = None, summary: str | None = None) -> list[Path]:
    """Write ``stem.png`` and ``stem.pdf`` (metadata without dates, so reruns diff cleanly), each
    naming its source (:func:`figure_source`: the experiment script, the summary and the git
    revision; PNG text chunks and PDF info entries :data:`SOURCE_KEYS`). The one place figures
    are saved."""
    import warnings

    source = figure_source(stem, script, summary)
    stem.parent.mkdir(parents=True, exist_ok=True)
    layout(fig)
    paths = [stem.with_suffix(".png"), stem.with_suffix(".pdf")]
    described = f"drawn by {source['Experiment']} from {source['Summary']} at git {source['GitRevision']}"
    fig.savefig(paths[0], metadata={"Software": None, "Description": described, **source})
    with warnings.catch_warnings():  # custom info keys are valid PDF; matplotlib warns on them
        warnings.filterwarnings("ignore", message="Unknown infodict keyword")
        fig.savefig(
            paths[1],
            metadata={
                "Creator": None,
                "Producer": None,
                "CreationDate": None,
                "Subject": described,
                **source,
            },
        )
    plt.close(fig)
    return paths


def _texts(fig: Any) -> list[Any]:
    """Every drawn, non-empty :class:`~matplotlib.text.Text` of ``fig``: the figure's texts and
    suptitle, each axes' titles, axis labels, offset texts, the tick labels of the ticks in view,
    its texts and annotations, and its legend's texts and title."""
    from matplotlib.text import Text

    out: list[Any] = [*fig.texts]
    for name in ("_suptitle", "_supxlabel", "_supylabel"):
        if getattr(fig, name, None) is not None:
            out.append(getattr(fig, name))
    legends = list(fig.legends)
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        out += [ax.title, ax._left_title, ax._right_title]
        for axis in (ax.xaxis, ax.yaxis):
            if not axis.get_visible():
                continue
            out += [axis.label, axis.get_offset_text()]
            for tick in axis._update_ticks():  # the ticks in view: the ones drawn
                out += [t for t in (tick.label1, tick.label2) if tick.get_visible() and t.get_visible()]
        out += [t for t in ax.texts if isinstance(t, Text)]
        if ax.get_legend() is not None:
            legends.append(ax.get_legend())
    for leg in legends:
        if leg.get_visible():
            out += [leg.get_title(), *leg.get_texts()]
    return [t for t in dict.fromkeys(out) if t.get_visible() and t.get_text().strip() and t.get_figure() is not None]


def text_problems(fig: Any, tolerance: float = 1.0) -> list[str]:
    """What makes ``fig``'s text unreadable, one line each (empty: none): a text that leaves the
    canvas, and two texts that overlap (within an axes or across axes), by more than ``tolerance``
    pixels. Drawn at the resolution :func:`save` writes (small text's width depends on it); call it
    on the figure as it is saved (after :func:`layout`)."""
    dpi = plt.rcParams["savefig.dpi"]
    before = fig.dpi
    if dpi != "figure":
        fig.set_dpi(dpi)
    try:
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        canvas = fig.bbox.frozen()
        boxes = [(t, t.get_window_extent(renderer).frozen()) for t in _texts(fig)]
    finally:
        fig.set_dpi(before)
    def name(t: Any) -> str:
        text = " ".join(t.get_text().split())
        return repr(text if len(text) <= 60 else text[:57] + "...")

    problems = []
    for t, b in boxes:
        out = max(canvas.x0 - b.x0, b.x1 - canvas.x1, canvas.y0 - b.y0, b.y1 - canvas.y1)
        if out > tolerance:
            problems.append(f"{name(t)} leaves the canvas by {out:.0f} px")
    for i, (t, b) in enumerate(boxes):
        for u, c in boxes[i + 1 :]:
            dx = min(b.x1, c.x1) - max(b.x0, c.x0)
            dy = min(b.y1, c.y1) - max(b.y0, c.y0)
            if dx > tolerance and dy > tolerance:
                problems.append(f"{name(t)} overlaps {name(u)} ({dx:.0f} x {dy:.0f} px)")
    return problems


def read_source(path: Path) -> dict[str, str]:
    """The :data:`SOURCE_KEYS` recorded in a saved PNG or PDF (missing keys left out)."""
    path = Path(path)
    if path.suffix == ".png":
        from PIL import Image

        with Image.open(path) as im:
            text = dict(getattr(im, "text", {}) or {})
        return {k: text[k] for k in SOURCE_KEYS if k in text}
    import re

    data = path.read_bytes()
    out = {}
    for key in SOURCE_KEYS:
        m = re.search(rb"/" + key.encode() + rb" \(((?:[^()\\]|\\.)*)\)", data)
        if m:
            out[key] = re.sub(rb"\\(.)", rb"\1", m.group(1)).decode("latin-1")
    return out


def paired_bars(
    ax: Any, mazes: Sequence[str], arms: dict[str, list[list[float]]], ylabel: str,
    capped: dict[str, list[list[bool]]] | None = None, legend: bool = True,
) -> None:  # fmt: skip
    """Per maze, one bar per arm (mean, 95 % percentile bootstrap interval, never below 0 for a
    count) and the per-seed values as dots: filled where the run solved, hollow at its cap where it
    hit its budget unsolved (``capped``, the same shape). ``arms[method][maze_index]`` is the
    per-seed list. ``legend``: the legend right of the panel, outside the bars."""
    from paper_repro.stats.resampling import bootstrap_ci

    width = 0.8 / max(len(arms), 1)
    cap_label = "hit its budget unsolved"  # on the first hollow marker only
    for j, (method, per_maze) in enumerate(arms.items()):
        for i, values in enumerate(per_maze):
            v = np.asarray(values, float)
            cap = np.asarray(capped[method][i], bool) if capped is not None else np.zeros(v.size, bool)
            ok = ~np.isnan(v)
            v, cap = v[ok], cap[ok]
            if v.size == 0:
                continue
            x = i + (j - (len(arms) - 1) / 2) * width
            mean = float(v.mean())
            lo, hi = bootstrap_ci(v, np.mean, n_resamples=1999, seed=0, method="percentile") if v.size > 1 else (np.nan, np.nan)
            ax.bar(
                x,
                mean,
                width * 0.9,
                color=METHOD_COLORS.get(method, CONTROL_COLORS.get(method, "gray")),
                label=METHOD_LABELS.get(method, CONTROL_LABELS.get(method, method)) if i == 0 else None,
                alpha=0.85,
            )
            if np.isfinite(lo):
                ax.errorbar(x, mean, yerr=[[mean - lo], [hi - mean]], color="k", lw=0.8, capsize=2)
            ax.plot(np.full(int((~cap).sum()), x), v[~cap], ".", color="k", ms=2, alpha=0.5)
            if cap.any():
                ax.plot(np.full(int(cap.sum()), x), v[cap], "o", mfc="none", mec="k", ms=3, mew=0.6, alpha=0.8,
                        label=cap_label)  # fmt: skip
                cap_label = None
    ax.set_xticks(range(len(mazes)), mazes)
    ax.set_ylabel(ylabel)
    if legend:
        ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)


def time_until_solved_figure(mazes: Sequence[str], columns: dict[str, dict[str, list[list[float]]]], title: str) -> Any:
    """Figs 6-8: time until solved and the updates behind it, per maze and arm (paired seeds).
    ``columns`` is :func:`paper_repro.study.comparisons.time_until_solved_columns`'s output."""
    fig, axes = figure(2, 1, width=3.4, height=2.9)
    capped = columns.get("capped")
    paired_bars(axes[0, 0], mazes, columns["time"], "wall s until solved", capped, legend=False)
    axes[0, 0].set_title(title)
    paired_bars(axes[0, 1], mazes, columns["updates"], "gradient updates until solved", capped)
    axes[0, 1].set_title("the updates behind it")
    caption(fig, "The paper's reading (secondary): the primary endpoints, at equal compute, are REPRODUCE.md's answer.",
            fontsize=6)  # fmt: skip
    return fig


# -- mazes and greedy paths (Figs 1-2, the policies figure, the training animation) -----------------
def maze_extent(size: int) -> tuple[float, float, float, float]:
    """imshow extent of :func:`paper_repro.env.maze.render_layout` (one border cell each side) that
    puts the centre of cell (row, col) at data point (x=col, y=row)."""
    return (-1.5, size + 0.5, size + 0.5, -1.5)


def draw_maze(ax: Any, layout: Any, image: np.ndarray | None = None, agent_cell: int | None = None) -> None:
    """The maze as the env renders it (``image`` from ``render()``, else ``render_layout``)."""
    from paper_repro.env.maze import render_layout

    img = render_layout(layout, agent_cell) if image is None else image
    ax.imshow(img, extent=maze_extent(layout.size), interpolation="nearest")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.grid(False)
    for spine in ax.spines.values():
        spine.set_visible(False)


def draw_trace(ax: Any, layout: Any, trace: Any, color: str) -> None:
    """A :class:`paper_repro.agent.policy.Trace` as arrows, one per move; a move that does not arrive
    is marked where it fails: x on the border (bump), X on the obstacle, o on the revisited cell."""
    from paper_repro.env.maze import ACTIONS

    n = len(trace.actions)
    if n == 0:
        return
    rows, cols = np.divmod(np.array(trace.cells[:n]), layout.size)
    d = ACTIONS[list(trace.actions)].astype(float)
    if trace.end == "wall":
        d[-1] *= 0.45  # the last arrow stops at the border it bumps into
    ax.quiver(cols, rows, d[:, 1], d[:, 0], color=color, angles="xy", scale_units="xy", scale=1,
              width=0.012, headwidth=3.5, headlength=3.5, headaxislength=3.2, zorder=3)  # fmt: skip
    er, ec = divmod(trace.end_cell, layout.size)
    if trace.end == "wall":
        ax.plot(cols[-1] + d[-1, 1], rows[-1] + d[-1, 0], "x", color="red", ms=9, mew=2.5, zorder=4)
    elif trace.end == "obstacle":
        ax.plot(ec, er, "X", color="red", ms=10, mec="white", zorder=4)
    elif trace.end == "loop":
        ax.plot(ec, er, "o", mfc="none", mec="red", ms=11, mew=2.2, zorder=4)


def describe_trace(trace: Any, shortest: int) -> str:
    """One line on how a greedy path ends, for a title."""
    return {
        "goal": f"arrives in {trace.moves} moves (shortest {shortest})",
        "wall": f"bumps the wall at move {trace.moves}",
        "obstacle": f"hits an obstacle at move {trace.moves}",
        "loop": f"loops at move {trace.moves}",
        "too long": f"no end after {trace.moves} moves",
    }[trace.end]


# -- the panels of the studies beyond the maze (experiments/beyond_*.py) -----------------------
def final_iqm_bars(ax: Any, measured: dict[str, Any], envs: Sequence[str], arms: Sequence[str],
                   colors: dict[str, str], ylabel: str) -> None:
    """Bars of each arm's final IQM return per env with its 95 % CI (``measured[env]["arms"][arm]
    ["final_iqm"]``), the arms side by side, each bar labelled with how many of its seeds reached the
    env's threshold (``solved`` / ``n``, where recorded): the figures of the studies beyond the maze."""
    width = 0.25
    for i, arm in enumerate(arms):
        q = [measured[e]["arms"][arm]["final_iqm"] for e in envs]
        pts = np.array([v["point"] for v in q])
        err = np.array([[v["point"] - v["ci_low"] for v in q], [v["ci_high"] - v["point"] for v in q]])
        xs = np.arange(len(envs)) + (i - 1) * width
        ax.bar(xs, pts, width, yerr=err, color=colors[arm], label=arm)
        for x, e, v in zip(xs, envs, q, strict=True):
            a = measured[e]["arms"][arm]
            if "solved" in a:
                n = a.get("n", len(a.get("final_return", [])))
                ax.annotate(f"{a['solved']}/{n}", (x, v["ci_high"]), xytext=(0, 2), textcoords="offset points",
                            ha="center", va="bottom", fontsize=5)  # fmt: skip
    ax.set_xticks(range(len(envs)), envs, fontsize=7)
    ax.set_ylabel(ylabel)
    ax.set_title("above a bar: seeds at the threshold", fontsize=7)
    ax.legend(fontsize=7)


def iqm_panel(ax: Any, curves: dict[str, tuple[np.ndarray, np.ndarray]], reps: int, colors: dict[str, str],
              threshold: float, xlabel: str, ylabel: str) -> None:  # fmt: skip
    """Each arm's IQM eval return with its 95 % band (``stats.aggregate.iqm_band``) from ``curves[arm]`` = (grid,
    runs × grid), the reward threshold dotted: the studies beyond the maze."""
    from paper_repro.stats.aggregate import iqm_band

    for arm, (grid, values) in curves.items():
        band = iqm_band(values, reps)
        ax.plot(grid, band[0], color=colors[arm], lw=1.2, label=arm)
        ax.fill_between(grid, band[1], band[2], color=colors[arm], alpha=0.2, lw=0)
    ax.axhline(threshold, color="0.4", lw=0.8, ls=":", label="reward threshold")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    compact_xticks(ax)


def compact_xticks(ax: Any, nbins: int = 4) -> None:
    """At most ``nbins`` x ticks, counts from 10,000 on in engineering notation (``80k``, ``1.2M``):
    long step counts do not run into each other."""
    from matplotlib.ticker import EngFormatter, FuncFormatter, MaxNLocator

    eng = EngFormatter(sep="")
    ax.xaxis.set_major_locator(MaxNLocator(nbins, min_n_ticks=2))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: eng(x) if abs(x) >= 10_000 else f"{x:g}"))


def km_panel(ax: Any, times: dict[str, tuple[np.ndarray, np.ndarray]], colors: dict[str, str], xlabel: str,
             ylabel: str) -> None:  # fmt: skip
    """Each arm's Kaplan–Meier P(reached the threshold) from ``times[arm]`` = (values, censored), a step
    curve with its pointwise CI: the studies beyond the maze."""
    from paper_repro.stats.survival import km

    for arm, (values, censored) in times.items():
        k = km(values, censored)
        t, p = k.steps()
        ax.plot(t, p, drawstyle="steps-post", color=colors[arm], label=arm)
        ax.fill_between(k.time, k.solved_low, k.solved_high, step="post", color=colors[arm], alpha=0.15, lw=0)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel(f"{xlabel} to threshold")
    ax.set_ylabel(ylabel)
    compact_xticks(ax)


def improvement_points(ax: Any, envs: Sequence[str], points: dict[str, list[tuple[float, float, float] | None]],
                       colors: dict[str, str], ylabel: str) -> None:  # fmt: skip
    """P(lazy > base) per env, ``points[base]`` = (estimate, CI low, CI high) or None per env, with
    0.5 dotted: the studies beyond the maze."""
    for i, (base, ps) in enumerate(points.items()):
        ys = [p[0] if p else np.nan for p in ps]
        lo = [p[0] - p[1] if p else 0 for p in ps]
        hi = [p[2] - p[0] if p else 0 for p in ps]
        ax.errorbar(np.arange(len(envs)) + (i - 0.5) * 0.2, ys, yerr=[lo, hi], fmt="o", color=colors[base],
                    label=f"P(lazy > {base})")  # fmt: skip
    ax.axhline(0.5, color="0.4", lw=0.8, ls=":")
    ax.set_xticks(range(len(envs)), envs, fontsize=7)
    ax.set_ylim(0, 1)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))  # beside the intervals, covering none
