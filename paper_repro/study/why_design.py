"""How many seeds the why scale runs (register A75): from the pooled powered sets' per-seed values of
the yoked contrast (lazy against its yoked control, ``ctrl.yoked.{rho}.{maze}``), the standard
deviation of each seed's influence on the relative change of means, the seeds at which the
equivalence margin ``claims.WHY_MARGIN`` has 80 % power (two one-sided tests at the 95 % CI, a true
difference of 0), and the minimum detectable effect at the pooled n. ``scales.WHY_SEEDS_NEEDED``
holds what :func:`seeds_needed` gives on the committed summaries (``tests/test_why_design.py``)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy.stats import norm

from paper_repro.study.claims import RHOS, WHY_MARGIN, WHY_POWER
from paper_repro.study.scales import MAZE_IDS

__all__ = ["influence_sd", "seeds_needed", "why_design"]


def influence_sd(baseline: Sequence[float], treatment: Sequence[float]) -> tuple[float, int]:
    """(sd, n) of the per-seed influence values of the relative change of means,
    ``(t_i - (1 + r) b_i) / mean(b)`` with ``r = mean(t) / mean(b) - 1``, over the pairs without a NaN."""
    b, t = np.asarray(baseline, dtype=float), np.asarray(treatment, dtype=float)
    ok = ~(np.isnan(b) | np.isnan(t))
    b, t = b[ok], t[ok]
    r = t.mean() / b.mean() - 1.0
    return float(np.std((t - (1.0 + r) * b) / b.mean(), ddof=1)), int(b.size)


def why_design(summaries: Sequence[Mapping[str, Any]], margin: float = WHY_MARGIN) -> dict[str, Any]:
    """Per maze and ρ, from the yoked claims' per-seed values of every summary in ``summaries``
    (pooled): the influence sd, the pooled n, the MDE at that n (80 % power, two-sided 95 %) and the
    seeds the ±``margin`` equivalence needs at 80 % power; per maze the larger need over ρ."""
    z_equiv = norm.ppf(0.975) + norm.ppf(1 - (1 - WHY_POWER) / 2)
    z_mde = norm.ppf(0.975) + norm.ppf(WHY_POWER)
    rows: dict[str, Any] = {}
    need: dict[str, int] = {}
    for maze, mz in MAZE_IDS.items():
        for r in RHOS:
            cid = f"ctrl.yoked.{r}.{mz}"
            values = [s["claims"][cid]["details"]["values"] for s in summaries]
            sd, n = influence_sd(np.concatenate([v["baseline"] for v in values]),
                                 np.concatenate([v["treatment"] for v in values]))  # fmt: skip
            n_equiv = math.ceil((z_equiv * sd / margin) ** 2)
            rows[cid] = {"sd": sd, "n": n, "mde": z_mde * sd / math.sqrt(n), "seeds_for_margin": n_equiv}
            need[maze] = max(need.get(maze, 0), n_equiv)
    return {"margin": margin, "power": WHY_POWER, "claims": rows, "seeds_needed": need}


def seeds_needed(summaries: Sequence[Mapping[str, Any]]) -> dict[str, int]:
    """Per maze, the seeds the why scale needs (A75): :func:`why_design`'s ``seeds_needed``."""
    return why_design(summaries)["seeds_needed"]
