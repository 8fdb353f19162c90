"""Is it the adaptivity or just fewer updates? Lazy learning (and the combined method) against
fixed-interval schedules that make about as many updates (not in the paper).

On 20×20 the lazy schedule trains at N = C2 = 6 for most steps, so a large part of its saving could
come from a lower replay ratio alone (Fedus et al. 2020), without the loss-adaptive switch of
Algorithm 1. The control arms train every N steps with N fixed: N = C2 = 6, N = C1 = 2, and N
*matched* to the lazy method's realised mean interval (env steps / updates) on the calibration seeds,
per maze (register A33). The combined method is compared with no repetition at a fixed N the same
way. The claims (``ctrl.*``, rules in ``paper_repro.study.claims``) read the modelled training time; the
updates to solve and the success rates of both arms are in each measurement's details.
"""

from __future__ import annotations

import sys
from pathlib import Path

from paper_repro.core.config import LAZY_METHODS
from paper_repro.plotting import caption, figure, paired_bars
from paper_repro.scripts import cli_main
from paper_repro.study.claims import Measurement
from paper_repro.study.comparisons import compare, paired_runs
from paper_repro.study.context import Context
from paper_repro.study.measures import column, until_solved
from paper_repro.study.scales import CONTROLS, MAZE_IDS, MAZE_KEYS_AND_MEAN

NAME = "controls"
CLAIMS = [f"ctrl.{c}.{m}" for c in CONTROLS for m in MAZE_KEYS_AND_MEAN]


def measure(ctx: Context) -> list[Measurement]:
    out = []
    for name in ctx.protocol.controls:
        method = CONTROLS[name][1]
        runs = paired_runs(ctx, lambda maze, m=method: ctx.arm(m, maze), lambda maze, n=name: ctx.control(n, maze))
        for maze, pair in runs.items():
            m = compare(ctx, f"ctrl.{name}.{MAZE_IDS[maze]}", {maze: pair}, "modelled")
            arms = [ctx.control_arm(name, maze, s) for s in ctx.protocol.seeds_for(maze)]
            m.details["control_arm"] = {"method": arms[0][0], "overrides": [dict(o) for o in dict.fromkeys(
                tuple(sorted(ov.items())) for _, ov in arms)]}  # fmt: skip
            out.append(m)
        if len(runs) == len(MAZE_IDS):
            out.append(compare(ctx, f"ctrl.{name}.mean", runs, "modelled"))
    return out


def draw(ctx: Context) -> list[Path]:
    mazes = [m for m in ctx.protocol.mazes if m in MAZE_IDS]
    fig, axes = figure(2, 2, width=4.6, height=2.6)
    for row, method in enumerate(LAZY_METHODS):
        names = [n for n in ctx.protocol.controls if CONTROLS[n][1] == method]
        arms = {method: [ctx.arm(method, m) for m in mazes]}
        for n in names:
            arms[n.replace("combined_", "")] = [ctx.control(n, m) for m in mazes]
        base = "traditional" if method == "lazy" else "norep"
        arms = {base: [ctx.arm(base, m) for m in mazes], **arms}
        times = {k: [column(r, lambda x: ctx.modelled(x, "solved")) for r in v] for k, v in arms.items()}
        updates = {k: [column(r, lambda x: until_solved(x, "updates")) for r in v] for k, v in arms.items()}
        paired_bars(axes[row, 0], mazes, times, "modelled training s\nuntil solved", legend=False)
        paired_bars(axes[row, 1], mazes, updates, "updates until solved (log)")
        n = sorted({len(ctx.protocol.seeds_for(m)) for m in mazes})
        axes[row, 0].set_title(f"{method} vs fixed-N controls\n(n = {'-'.join(map(str, n))} seeds per maze)")
        axes[row, 1].set_title(f"the updates behind it\n(reference: {base})")
        axes[row, 1].set_yscale("log")
    caption(fig, "Modelled training s: Σ count × measured unit cost (expectations/unit_costs.json), a cost-weighted "
            "count, not a clock; an unsolved run counts at its budget. The controls train every N env steps with N "
            "fixed: matched, N = the method's realised mean interval on the calibration seeds, per maze; fixed6, "
            "N = C2 = 6; fixed2, N = C1 = 2. Combined's controls are no repetition at that N. Bars: mean, 95 % "
            "bootstrap CI; dots: seeds.")  # fmt: skip
    return ctx.savefig(fig, NAME)


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
