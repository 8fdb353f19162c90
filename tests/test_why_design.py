"""The why scale's seed counts (register A75) come from the committed pooled sets' per-seed values."""

from __future__ import annotations

import json

import numpy as np

from paper_repro.core.paths import EXPECTATIONS
from paper_repro.study.scales import SCALES, WHY_BUDGET, WHY_SEEDS, WHY_SEEDS_NEEDED
from paper_repro.study.why_design import influence_sd, seeds_needed


def test_influence_sd_by_hand():
    # b = (1, 3), t = (2, 2): r = 0; influence (t - b) / mean(b) = (0.5, -0.5): sd = sqrt(0.5)
    sd, n = influence_sd([1.0, 3.0, np.nan], [2.0, 2.0, 1.0])
    assert n == 2 and np.isclose(sd, np.sqrt(0.5))


def test_declared_need_is_the_computation_on_the_committed_sets():
    summaries = [json.loads((EXPECTATIONS / f"{name}.json").read_text()) for name in ("powered", "powered_b")]
    assert seeds_needed(summaries) == WHY_SEEDS_NEEDED


def test_why_scale_runs_the_need_within_its_budget():
    why = SCALES["why"]
    for maze, n in WHY_SEEDS.items():
        assert len(why.seeds_for(maze)) == n
        assert n == max(min(WHY_SEEDS_NEEDED[maze], WHY_BUDGET[maze]), 2 * len(SCALES["powered"].seeds_for(maze)))
    assert not set(why.seeds) & (set(SCALES["powered"].seeds) | set(SCALES["powered_b"].seeds))
    assert min(why.calibration_seeds) == 50_000
