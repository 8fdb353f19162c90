# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # Tutorial: one maze, two schedules, one claim checked from the committed data
#
# What this walks through, with the package's own API only:
#
# 1. a maze as a Gymnasium environment, its layout and a shortest path;
# 2. one seed trained with the traditional schedule (an update every env step after C3) and with
#    lazy learning (§3.1: an update every C1 steps while the loss is above T, every C2 at or below),
#    and what each run cost;
# 3. the greedy path each learned, drawn with matplotlib;
# 4. the per-run tables behind the committed summaries (`data/powered.csv.gz`,
#    `data/powered_b.csv.gz`) and one primary claim recomputed from them, checked against
#    `expectations/powered.json`, `expectations/powered_b.json` and `expectations/powered_pooled.json`.
#
# Run it from a checkout: `python docs/tutorial.py` (or `nox -s tutorial`, what CI runs). It is a
# jupytext "percent" script: `jupytext --to notebook docs/tutorial.py` makes a notebook of it. The
# first run compiles the training kernels (a minute or two); later runs load them from the cache.
# The figure goes to `results/tutorial/` (set `TUTORIAL_OUT` for another folder).

# %%
from __future__ import annotations

import json
import os
import time
from pathlib import Path

import gymnasium as gym

import paper_repro.env.maze  # noqa: F401  (registers paper_repro/Maze-{10x10,15x15,20x20}-v0)
from paper_repro import make_config, train
from paper_repro.core.paths import DEFAULT_RESULTS, EXPECTATIONS, REPO_ROOT

T0 = time.perf_counter()
OUT = Path(os.environ.get("TUTORIAL_OUT") or DEFAULT_RESULTS / "tutorial")
OUT.mkdir(parents=True, exist_ok=True)
SEED = 0

# %% [markdown]
# ## 1. The maze
#
# `gym.make` gives the paper's 10×10 maze; its layout (obstacles, start, goal) comes from the seed
# passed to `reset`. A training run with seed `s` draws its layout from its own seed stream, so to
# look at the maze that run `s` trains on, reset with the seed the trainer derives
# (`paper_repro.agent.trainer.seed_streams(s)["layout"]`, as `paper_repro.agent.policy.run_env` does).

# %%
from paper_repro.agent.trainer import seed_streams  # noqa: E402
from paper_repro.env.maze import shortest_path  # noqa: E402

env = gym.make("paper_repro/Maze-10x10-v0")
layout_seed = int(seed_streams(SEED)["layout"].generate_state(1)[0])
obs, info = env.reset(seed=layout_seed)
layout = env.unwrapped.layout
print(
    f"{layout.size}x{layout.size} maze, {int(layout.obstacles.sum())} obstacles, start {layout.start}, "
    f"goal {layout.goal}, observation {obs}, actions {env.action_space}"
)
marks = {layout.start: "S", layout.goal: "G"}  # S start, G goal, # obstacle
for r in range(layout.size):
    print("".join(marks.get((r, c), "#" if layout.obstacles[r, c] else ".") for c in range(layout.size)))
path = shortest_path(layout.obstacles, layout.start, layout.goal)
print(f"shortest path: {layout.shortest_path_length} moves: {' -> '.join(map(str, path))}")
assert len(path) - 1 == layout.shortest_path_length
env.close()

# %% [markdown]
# ## 2. Train the traditional and the lazy schedule on one seed
#
# `make_config(maze, method, **overrides)` is the paper's configuration (Table I) for a method;
# `train(config, seed)` runs it until the greedy path from the start is a shortest one
# (`solved`), or until a budget. The budget here is small (`max_env_steps`) so that the tutorial
# stays short; the paper's protocol is `nox -s reproduce`. Lazy learning uses the config's default
# threshold T (`config.lazy.threshold`); the study calibrates T per maze and seed set instead.
#
# The cost of a run is counted, not timed: `updates` (gradient steps) and `env_steps`; the
# study's compute is env steps + ρ × updates (ρ = the cost of an update in env steps).

# %%
BUDGET = 30_000  # env steps
runs = {}
for method in ("traditional", "lazy"):
    config = make_config("10x10", method, max_env_steps=BUDGET)
    runs[method] = train(config, seed=SEED)
    c = runs[method].counters
    print(
        f"{method:>11}: solved={bool(c['solved'])}  updates={c['updates']}  env_steps={c['env_steps']}  "
        f"episodes={c['episodes']}  compute(rho=2)={c['env_steps'] + 2 * c['updates']}  "
        f"compute(rho=32)={c['env_steps'] + 32 * c['updates']}  "
        f"train {c['wall_time_s']:.2f} s (+ compile {c['compile_time_s']:.1f} s)"
    )
print(
    f"lazy: T = {runs['lazy'].config.lazy.threshold}, C1 = {runs['lazy'].config.lazy.c1}, "
    f"C2 = {runs['lazy'].config.lazy.c2}, C3 = {runs['lazy'].config.learning_starts}"
)
trad, lazy = (runs[m].counters for m in ("traditional", "lazy"))
print(
    f"lazy made {lazy['updates'] / trad['updates']:.0%} of traditional's updates "
    f"in {lazy['env_steps'] / trad['env_steps']:.0%} of its env steps: one seed says little, "
    "which is why the study pairs many seeds (part 4)"
)

# %% [markdown]
# ## 3. The greedy path each run learned
#
# A run keeps its final network (`final_state["eval_net"]`); `greedy_actions` gives the greedy
# action of every cell and `greedy_trace` follows it from the start, saying how the path ends
# (goal, wall, obstacle, loop). This is what `experiments/policies.py` draws for the stored runs.

# %%
from paper_repro.agent.policy import greedy_actions, greedy_trace  # noqa: E402
from paper_repro.plotting import METHOD_COLORS, describe_trace, draw_maze, draw_trace, figure  # noqa: E402

fig, axes = figure(2, 1, width=3.3, height=3.5)
for ax, (method, run) in zip(axes[0], runs.items(), strict=True):
    trace = greedy_trace(layout, greedy_actions(run.config, run.final_state["eval_net"], layout))
    draw_maze(ax, layout)
    rs, cs = zip(*path, strict=True)
    ax.plot(cs, rs, ":", color="gray", lw=1.5)
    draw_trace(ax, layout, trace, METHOD_COLORS[method])
    how = describe_trace(trace, layout.shortest_path_length)
    ax.set_title(f"{method}, seed {SEED}\n{how}", fontsize=8.5)
    print(f"{method:>11}: greedy path {how}")
fig.suptitle("greedy path from the start (arrows); dotted: a shortest path", fontsize=8.5, y=0.02)
figure_path = OUT / "greedy_paths.png"
fig.savefig(figure_path, bbox_inches="tight")
print(f"figure -> {figure_path}")

# %% [markdown]
# ## 4. A primary claim, recomputed from the committed per-run tables
#
# `data/<scale>.csv.gz` holds one row per run the primary claims read (arm, maze, seed, the
# calibration draw its T came from, counts at the solve and at the end). `read_table` reads one;
# `TableSource` serves the rows the way a run store does, to the same endpoint functions that
# produced the committed summaries.
#
# The claim: `primary.compute.rho32.lazy.15`, lazy vs traditional on 15×15, the relative change of
# the mean compute to solve (env steps + 32 × updates, every arm followed to the traditional arm's
# whole budget, an unsolved run counting that horizon), paired by seed. Its estimate and
# bootstrap CIs are recomputed per seed set with `paired_estimate` (the committed run's first
# bootstrap seed, its resample count, the draws as clusters), then for both sets pooled (strata
# maze × set, one group per maze), as `paper_repro.study.pooling` does.

# %%
from paper_repro.study.claims import CLAIMS, MONTE_CARLO_SEEDS  # noqa: E402
from paper_repro.study.dataset import TableSource, read_table  # noqa: E402
from paper_repro.study.endpoints import ENDPOINT_FUNCTIONS, paired_estimate  # noqa: E402
from paper_repro.study.primary import arm_values  # noqa: E402

CLAIM, MAZE, ENDPOINT = "primary.compute.rho32.lazy.15", "15x15", "compute.rho32"
fn, kind = ENDPOINT_FUNCTIONS[ENDPOINT]
family_size = sum(1 for c in CLAIMS.values() if c.family == CLAIMS[CLAIM].family)
print(f"{CLAIM}: {CLAIMS[CLAIM].what}")


def show(label: str, got: dict, committed: dict) -> None:
    """Print the recomputed and the committed number side by side, and assert they agree to the
    printed digits."""
    ours = f"{got['estimate']:+.4f} [{got['ci'][0]:+.4f}, {got['ci'][1]:+.4f}] n={got['n']}"
    theirs = f"{committed['ours']:+.4f} [{committed['ci_low']:+.4f}, {committed['ci_high']:+.4f}] n={committed['n']}"
    print(f"{label:>9}: recomputed {ours}")
    print(f"{'':>9}  committed  {theirs}")
    d = committed["details"]
    print(
        f"{'':>9}  bootstrap p: recomputed {got['p_value']:.4f}, committed {d['p_value']:.4f}; "
        f"committed p_holm {d['p_holm']:.4f}, direction label {committed['direction']!r}"
    )
    fam = committed["details"]["ci_family"]
    print(
        f"{'':>9}  family-level CI (level {got['family_level']:.4f}): recomputed "
        f"[{got['ci_family'][0]:+.4f}, {got['ci_family'][1]:+.4f}], committed [{fam[0]:+.4f}, {fam[1]:+.4f}]"
    )
    assert ours == theirs, f"{label}: recomputed {ours}, committed {theirs}"
    assert f"{got['p_value']:.4f}" == f"{d['p_value']:.4f}"
    assert f"{got['ci_family'][0]:+.4f} {got['ci_family'][1]:+.4f}" == f"{fam[0]:+.4f} {fam[1]:+.4f}"


strata, draws = {}, {}
for name, key in (("powered", "A"), ("powered_b", "B")):
    rows = read_table(REPO_ROOT / "data" / f"{name}.csv.gz")
    summary = json.loads((EXPECTATIONS / f"{name}.json").read_text())
    source = TableSource(rows, summary)
    base, _, _ = arm_values(source.followed("traditional", MAZE), fn, source.budget)
    treat, _, _ = arm_values(source.followed("lazy", MAZE), fn, source.budget)
    seeds = source.protocol.seeds_for(MAZE)
    strata[(MAZE, key)] = (base, treat)
    draws[(MAZE, key)] = [source.draw_of(MAZE, s) for s in seeds]
    print(
        f"data/{name}.csv.gz: {len(rows)} runs; {MAZE}: {len(seeds)} seeds, budget {source.budget} env steps"
    )
    got = paired_estimate(
        {MAZE: strata[(MAZE, key)]},
        kind=kind,
        draws={MAZE: draws[(MAZE, key)]},
        family_size=family_size,
        n_resamples=source.protocol.n_resamples,
        seed=MONTE_CARLO_SEEDS[0],
    )
    show(name, got, summary["claims"][CLAIM])

pooled_summary = json.loads((EXPECTATIONS / "powered_pooled.json").read_text())
got = paired_estimate(
    strata,
    kind=kind,
    group_of={k: k[0] for k in strata},
    draws=draws,
    family_size=family_size,
    n_resamples=pooled_summary["n_resamples"],
    seed=MONTE_CARLO_SEEDS[0],
)
show("pooled", got, pooled_summary["claims"][CLAIM])

# %% [markdown]
# What it shows: the numbers in the committed JSON are what the package's own code computes from
# the committed per-run tables, with no training and no run cache (`nox -s verify_data` does this
# for every primary claim, labels included). A negative estimate means lazy learning reached a
# solved 15×15 maze with less compute than the traditional schedule at ρ = 32 (the mean over the
# paired seeds); the interval says how sure that is. The labels are not read off the 95 % CI: the
# direction comes from Holm's step-down test over the claim's whole family (every maze and method
# of the endpoint; `p_holm` above), repeated under every Monte-Carlo bootstrap seed, and the size
# from the family-level (Bonferroni) CI. So a 95 % CI on one side of 0 can still carry
# `undetermined`, and two seed sets analysed together can settle what one alone does not.
# REPRODUCE.md gives every claim with its interval and the rules declared before the runs.

# %%
print(f"tutorial done in {time.perf_counter() - T0:.1f} s")
