"""Table II / §4.3: how many random actions are unnecessary repetitions (traditional method).

Paper: 13258 / 24435 / 36850 random actions, 4027 / 7763 / 11839 repetitions, 30.37 / 31.77 /
32.13 %, mean 31.42 %. Both readings of A13 are counted: *back* (s_{t+1} = s_{t-1}, the claim's
metric) and *stay* (a bump, s_{t+1} = s_t); both per-run means and sums over the runs (A17). The
traditional runs are counted over their whole length: until solved or the budget, and at least
the protocol's fixed budget of 300 episodes (``min_episodes``).

A49: an episode's first action can never be a repetition (there is no previous state), yet it is
in the paper's denominator. The claim keeps the paper's reading (all random actions); the
details and the table also give the percentage over the random actions after an episode's first
step (``random_actions - first_step_random_actions``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from paper_repro.scripts import cli_main
from paper_repro.stats import paired as stats
from paper_repro.study.claims import Measurement
from paper_repro.study.context import Context
from paper_repro.study.scales import MAZE_IDS, MAZE_KEYS

NAME = "table2_repetition"
CLAIMS = [f"table2.{k}.{m}" for m in MAZE_KEYS for k in ("random", "repeat", "pct")] + [
    "table2.pct.mean"
]


def _counts(ctx: Context, maze: str) -> dict[str, np.ndarray]:
    runs = [r for r in ctx.by_seed("traditional", maze) if r is not None]
    get = lambda k: np.array([r.counters.get(k, np.nan) for r in runs], dtype=float)  # noqa: E731
    return {
        "random": get("random_actions"),
        "back": get("repetitions_back"),
        "stay": get("repetitions_stay"),
        "first": get("first_step_random_actions"),
    }


def pct_after_first_step(c: dict[str, np.ndarray]) -> np.ndarray:
    """Per run: repetitions (back) / random actions taken after an episode's first step (A49)."""
    return c["back"] / np.maximum(c["random"] - c["first"], 1)


def measure(ctx: Context) -> list[Measurement]:
    out, pcts = [], []
    n_res = ctx.protocol.n_resamples
    for maze, mz in MAZE_IDS.items():
        if maze not in ctx.protocol.mazes:
            continue
        c = _counts(ctx, maze)
        n = len(c["random"])
        pct = c["back"] / np.maximum(c["random"], 1)
        pct_stay = c["stay"] / np.maximum(c["random"], 1)
        pcts.append(pct)
        extra = {
            "sum_over_runs_random": float(c["random"].sum()),
            "sum_over_runs_back": float(c["back"].sum()),
            "sum_over_runs_stay": float(c["stay"].sum()),
            "pct_stay_mean": float(pct_stay.mean()),
            "pct_pooled_over_runs": float(c["back"].sum() / max(c["random"].sum(), 1)),
            # A49: the other denominator, without each episode's first step (never a repetition)
            "first_step_random_mean": float(c["first"].mean()),
            "first_step_share_of_random": float(np.mean(c["first"] / np.maximum(c["random"], 1))),
            "pct_after_first_step_mean": float(pct_after_first_step(c).mean()),
        }
        lo, hi = stats.bootstrap_ci(c["random"], n_resamples=n_res)
        out.append(Measurement(f"table2.random.{mz}", float(c["random"].mean()), lo, hi, n, details=extra))
        lo, hi = stats.bootstrap_ci(c["back"], n_resamples=n_res)
        out.append(Measurement(f"table2.repeat.{mz}", float(c["back"].mean()), lo, hi, n))
        lo, hi = stats.bootstrap_ci(pct, n_resamples=n_res)
        out.append(Measurement(f"table2.pct.{mz}", float(pct.mean()), lo, hi, n, details=extra))
    if len(pcts) == 3:
        n = min(len(p) for p in pcts)  # the seeds every maze has (the powered scale runs more on some)
        per_seed = np.mean(np.vstack([p[:n] for p in pcts]), axis=0)
        lo, hi = stats.bootstrap_ci(per_seed, n_resamples=n_res)
        out.append(Measurement("table2.pct.mean", float(per_seed.mean()), lo, hi, len(per_seed)))
    return out


def draw(ctx: Context) -> list[Path]:
    rows = [
        "| maze | random actions / run | back (s_{t+1}=s_{t-1}) | % back | stay (bump) | % stay | "
        "sums over runs: random / back | first-step random / run | % back after first steps (A49) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for maze in ctx.protocol.mazes:
        c = _counts(ctx, maze)
        r, b, s = c["random"], c["back"], c["stay"]
        rows.append(
            f"| {maze} | {r.mean():.0f} | {b.mean():.0f} | {100 * np.mean(b / np.maximum(r, 1)):.2f} | "
            f"{s.mean():.0f} | {100 * np.mean(s / np.maximum(r, 1)):.2f} | {r.sum():.0f} / {b.sum():.0f} | "
            f"{c['first'].mean():.0f} | {100 * pct_after_first_step(c).mean():.2f} |"
        )
    path = ctx.figures_dir / "table2_repetition.md"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(
        "# Table II: unnecessary repetition among random actions (traditional runs)\n\n"
        + "\n".join(rows)
        + "\n"
    )
    return [path]


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
