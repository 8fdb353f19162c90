"""Every figure reads without the text: no title, label, tick label, legend text or note leaves the
canvas or runs into another (:func:`paper_repro.plotting.text_problems`, on the figure as
:func:`paper_repro.plotting.save` lays it out).

Drawn by the experiments' own ``draw``: from the committed summaries and tables where that is what
the committed figure is drawn from (the claims forests, the primary survival curves, the aggregate
metrics, the ablations), and with stand-in numbers in place of the stored runs for the figures
drawn from runs (the cost ratio, the cost model, the controls, Figs 6-8's layout, the studies beyond
the maze): the text, the ticks and the layout are the same whatever the numbers, and a tiny
reproduction costs minutes of training and compiling.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from paper_repro import plotting
from paper_repro.core.paths import EXPECTATIONS
from paper_repro.experiments import load_experiment
from paper_repro.study.context import Context
from paper_repro.study.scales import SCALES


@pytest.fixture
def drawn(monkeypatch: pytest.MonkeyPatch) -> dict[str, list[str]]:
    """``{figure stem: its text problems}`` of every figure saved while the test runs."""
    found: dict[str, list[str]] = {}
    real = plotting.save

    def save(fig: Any, stem: Path, **kw: Any) -> list[Path]:
        plotting.layout(fig)
        found[Path(stem).name] = plotting.text_problems(fig)
        return real(fig, stem, **kw)

    monkeypatch.setattr(plotting, "save", save)
    return found


def context(tmp_path: Path, scale: str = "full") -> Context:
    sweep = {"results_dir": tmp_path / "results", "workers": 1, "executor": None, "scheduler": None, "progress": False}
    return Context(SCALES[scale], sweep, offline=True, figures_dir=tmp_path / "figures")


def committed(name: str) -> dict[str, Any]:
    return json.loads((EXPECTATIONS / name).read_text())


def assert_readable(drawn: dict[str, list[str]], stems: set[str]) -> None:
    assert set(drawn) == stems
    problems = [f"{stem}: {p}" for stem, ps in sorted(drawn.items()) for p in ps]
    assert not problems, "\n".join(problems)


def test_the_helper_finds_a_clipped_label_and_an_overlap() -> None:
    fig, axes = plotting.figure()
    ax = axes[0, 0]
    ax.set_xlabel("a label far too long to fit under a panel this narrow, clipped at both edges")
    ax.text(0.5, 0.5, "one", transform=ax.transAxes)
    ax.text(0.5, 0.5, "two", transform=ax.transAxes)
    problems = plotting.text_problems(fig)
    assert any("leaves the canvas" in p for p in problems)
    assert any("'one' overlaps 'two'" in p for p in problems)
    fig, axes = plotting.figure()
    axes[0, 0].plot([0, 1], [0, 1])
    plotting.layout(fig)
    assert plotting.text_problems(fig) == []


def test_the_figures_of_committed_files(tmp_path: Path, drawn: dict[str, list[str]]) -> None:
    load_experiment("claims_forest").draw(context(tmp_path))
    load_experiment("primary_endpoints").draw(context(tmp_path))  # the pooled powered tables, data/
    ctx = context(tmp_path)
    ctx._memo["aggregate_metrics"] = committed("full.json")["reports"]["aggregate_metrics"]
    load_experiment("aggregate_metrics").draw(ctx)
    for scale in ("full", "quick"):
        ctx = context(tmp_path / scale, scale)
        ctx._memo["ablations"] = committed(f"ablations_{scale}.json")["rows"]
        load_experiment("ablations").draw(ctx)
        drawn[f"ablations_{scale}"] = drawn.pop("ablations")
    assert_readable(drawn, {"claims_forest", "primary_forest", "primary_survival", "aggregate", "ablations_full",
                            "ablations_quick"})  # fmt: skip


# -- stand-ins for stored runs ------------------------------------------------------------------------
RNG_SEED = 0


def test_cost_ratio_cost_model_and_controls(tmp_path: Path, drawn: dict[str, list[str]],
                                             monkeypatch: pytest.MonkeyPatch) -> None:  # fmt: skip
    rng = np.random.default_rng(RNG_SEED)
    ctx = context(tmp_path)
    cost_ratio = load_experiment("cost_ratio")
    per_method = {"traditional": (1.0, 1.0), "lazy": (1.1, 0.25), "norep": (0.9, 0.9), "combined": (0.8, 0.2)}
    monkeypatch.setattr(cost_ratio, "counts", lambda ctx, m, maze: tuple(
        1e5 * f * rng.uniform(0.5, 1.5, 10) for f in per_method[m]))  # fmt: skip
    cost_ratio.draw(ctx)

    cost_model = load_experiment("cost_model")
    rows = [{"run": f"r{i}", "method": m, "maze": 10, "modelled_s": (s := float(rng.uniform(1, 300))),
             "measured_s": s * float(rng.uniform(0.8, 1.3))}
            for i, m in enumerate(["traditional", "lazy", "norep", "combined"] * 30)]  # fmt: skip
    monkeypatch.setattr(cost_model, "pairs", lambda ctx: rows)
    cost_model.draw(ctx)

    controls = load_experiment("controls")

    def runs(*_: Any) -> list[dict[str, float]]:
        return [{"t": float(rng.uniform(5, 300)), "updates": float(rng.uniform(1e3, 3e5))} for _ in range(10)]

    monkeypatch.setattr(controls, "until_solved", lambda r, key: r[key])
    fake = SimpleNamespace(protocol=SCALES["full"], arm=runs, control=runs, modelled=lambda r, point: r["t"],
                           savefig=ctx.savefig)  # fmt: skip
    controls.draw(fake)

    mazes = ["10x10", "15x15", "20x20"]
    columns = {k: {m: [list(rng.uniform(1, 300, 10)) for _ in mazes] for m in ("traditional", "lazy")}
               for k in ("time", "updates")}  # fmt: skip
    columns["capped"] = {m: [list(rng.uniform(size=10) < 0.2) for _ in mazes] for m in ("traditional", "lazy")}
    ctx.savefig(plotting.time_until_solved_figure(mazes, columns, "lazy vs traditional (Fig 6)"), "fig6_lazy")
    assert_readable(drawn, {"cost_ratio", "cost_model", "controls", "fig6_lazy"})


def _curves(rng: np.random.Generator, runs: list[Any], clock: str, n: int, top: float) -> tuple[np.ndarray, np.ndarray]:
    """Stand-in eval curves: a rise to ``top`` on a grid as long as a study's budget."""
    end = {"eval_step": 1.2e5, "eval_updates": 6e4}.get(clock, 240.0)
    grid = np.linspace(end / n, end, n)
    rise = 1 - np.exp(-grid[None, :] / (end * rng.uniform(0.1, 0.5, (len(runs), 1))))
    return grid, top * rise


def _times(rng: np.random.Generator, runs: list[Any], clock: str, *_: Any) -> tuple[np.ndarray, np.ndarray]:
    end = {"eval_step": 1.2e5, "eval_updates": 6e4}.get(clock, 240.0)
    return end * rng.uniform(0.1, 1.0, len(runs)), rng.uniform(size=len(runs)) < 0.3


def test_the_studies_beyond_the_maze(tmp_path: Path, drawn: dict[str, list[str]], monkeypatch: pytest.MonkeyPatch) -> None:
    from paper_repro.stats import aggregate
    from paper_repro.study import transfer

    rng = np.random.default_rng(RNG_SEED)
    # the bands' bootstrap (one per grid point) is what the figure shows, not what its text needs
    monkeypatch.setattr(aggregate, "iqm_band", lambda values, reps: np.percentile(values, [50, 25, 75], axis=0))
    monkeypatch.setattr(transfer, "time_to_threshold", lambda runs, clock, *a: _times(rng, runs, clock))
    monkeypatch.setattr(transfer, "write_table", lambda ctx, name, table: tmp_path / f"{name}.md")

    def stand_ins(env: str) -> list[Any]:
        return [SimpleNamespace(env=env) for _ in range(10)]

    classic = load_experiment("beyond_classic_control")
    measured = committed("beyond_full.json")["envs"]
    top = {e: m["arms"]["zoo"]["reward_threshold"] for e, m in measured.items()}
    blocks = {e: {"runs": {a: stand_ins(e) for a in classic.ARMS}} for e in measured}
    scale = SimpleNamespace(grid=40, reps=100, seeds=tuple(range(10)), overrides={})
    monkeypatch.setattr(classic, "on_grid", lambda rs, clock, n, costs=None: _curves(rng, rs, clock, n, top[rs[0].env]))
    monkeypatch.setattr(classic, "classic_study", lambda ctx: {"scale": scale, "blocks": blocks, "measured": measured})
    monkeypatch.setattr(classic, "verdict_table", lambda measured: "")
    classic.draw(context(tmp_path))

    sb3 = load_experiment("beyond_sb3")
    study = committed("beyond_sb3_full.json")["measured"]
    runs = {e: {a: stand_ins(e) for a in sb3.ARMS} for e in study}
    sb3_scale = SimpleNamespace(name="full", grid=40, reps=100, seeds=tuple(range(10)), n_timesteps=None)
    monkeypatch.setattr(transfer, "on_grid", lambda rs, clock, n, costs=None: _curves(rng, rs, clock, n,
                                                                                    study[rs[0].env]["threshold"]))  # fmt: skip
    monkeypatch.setattr(sb3, "sb3_study", lambda ctx: {"scale": sb3_scale, "measured": study, "runs": runs})
    monkeypatch.setattr(sb3, "claims_table", lambda measured: "")
    sb3.draw(context(tmp_path))
    assert_readable(drawn, {"beyond_curves", "beyond_survival", "beyond_final", "beyond_sb3_curves",
                            "beyond_sb3_survival", "beyond_sb3_final"})  # fmt: skip
