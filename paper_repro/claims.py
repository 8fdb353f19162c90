"""The claims registry: every number of ``shared/paper/claims.md``, its metric, tolerance and
verdict rule — fixed in code *before* any measurement, never tuned afterwards.

Verdicts: ``reproduced``, ``partly``, ``not reproduced``, ``inconclusive`` (the data cannot say).

Rules (``Claim.rule``):

``effect``
    A paired relative change (treatment vs traditional, a fraction: -0.4779 is a 47.79 % cut), the
    paper's statistic: mean time of the treatment over mean time of the traditional method, minus 1
    (for an average over mazes, the mean of the per-maze changes). With m that change, [lo, hi] its
    95 % paired bootstrap CI over seeds, p the paper's value, tol the
    tolerance (absolute, in the same fraction units) and mde the smallest effect the paired
    design can detect (80 % power):

    * the CI excludes 0 on the paper's side: ``reproduced`` if |m - p| <= tol, else ``partly``
      (the direction holds, the size does not);
    * the CI excludes 0 on the other side: ``not reproduced``;
    * the CI contains 0: ``not reproduced`` if the CI also excludes [p - tol, p + tol] (the
      paper's effect is ruled out) and mde <= |p|; otherwise ``inconclusive``.
``value``
    A level (e.g. a percentage as a fraction): ``reproduced`` if |m - p| <= tol, ``partly`` if
    |m - p| <= 2 tol, ``not reproduced`` if the CI lies entirely outside [p - 2 tol, p + 2 tol],
    otherwise ``inconclusive``.
``ratio``
    A count whose absolute size depends on run length: ``reproduced`` if ours / paper lies in
    [1/tol, tol], ``partly`` within [1/tol², tol²], else ``not reproduced``.
``config``
    A setting: ``reproduced`` if ours equals the paper's, ``partly`` if it is one reading of an
    ambiguous text (noted), else ``not reproduced``.
``boolean``
    A qualitative claim an experiment turns into a pass/partial/fail test it documents;
    the experiment supplies the verdict through ``Measurement.verdict``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from paper_repro.store import json_safe

__all__ = ["CLAIMS", "VERDICTS", "Claim", "Measurement", "verdict"]

VERDICTS = ("reproduced", "partly", "not reproduced", "inconclusive")


@dataclass(frozen=True)
class Claim:
    id: str
    what: str
    paper: float | str | None
    """The paper's value, in the metric's units (fractions for percentages)."""
    metric: str
    rule: str
    tolerance: float | None = None
    paper_text: str = ""
    """The paper's value as printed."""


@dataclass
class Measurement:
    """Our number for one claim: the point estimate, its CI, n, and anything that explains it."""

    claim: str
    ours: float | str | None
    ci_low: float | None = None
    ci_high: float | None = None
    n: int | None = None
    mde: float | None = None
    verdict: str | None = None  # set by `verdict()` unless the rule is ``boolean``
    details: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        c = CLAIMS[self.claim]
        return {
            "claim": self.claim,
            "what": c.what,
            "paper": c.paper,
            "paper_text": c.paper_text,
            "metric": c.metric,
            "rule": c.rule,
            "tolerance": c.tolerance,
            "ours": json_safe(self.ours),
            "ci_low": json_safe(self.ci_low),
            "ci_high": json_safe(self.ci_high),
            "n": self.n,
            "mde": json_safe(self.mde),
            "verdict": self.verdict,
            "details": json_safe(self.details),
        }


def _fin(x: Any) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


def verdict(m: Measurement) -> str:
    """Apply the claim's declared rule to a measurement (see the module docstring)."""
    c = CLAIMS[m.claim]
    if c.rule == "boolean":
        if m.verdict not in VERDICTS:
            raise ValueError(f"{m.claim}: a boolean claim needs the experiment's verdict")
        return m.verdict
    if c.rule == "config":
        return (
            m.verdict if m.verdict in VERDICTS else ("reproduced" if m.ours == c.paper else "not reproduced")
        )
    p, tol, x = c.paper, c.tolerance, m.ours
    assert isinstance(p, (int, float)) and tol is not None
    if not _fin(x):
        return "inconclusive"
    if c.rule == "ratio":
        if p == 0:
            return "inconclusive"
        r = x / p
        if 1 / tol <= r <= tol:
            return "reproduced"
        return "partly" if 1 / tol**2 <= r <= tol**2 else "not reproduced"
    lo, hi = m.ci_low, m.ci_high
    if c.rule == "value":
        if abs(x - p) <= tol:
            return "reproduced"
        if abs(x - p) <= 2 * tol:
            return "partly"
        if _fin(lo) and _fin(hi) and (hi < p - 2 * tol or lo > p + 2 * tol):
            return "not reproduced"
        return "inconclusive"
    if c.rule == "effect":
        if not (_fin(lo) and _fin(hi)):
            return "inconclusive"
        sign = 1.0 if p > 0 else -1.0
        if sign * lo > 0 and sign * hi > 0:  # CI excludes 0 on the paper's side
            return "reproduced" if abs(x - p) <= tol else "partly"
        if sign * lo < 0 and sign * hi < 0:  # CI excludes 0 on the other side
            return "not reproduced"
        powered = _fin(m.mde) and m.mde <= abs(p)
        rules_out_paper = hi < p - tol or lo > p + tol
        return "not reproduced" if rules_out_paper and powered else "inconclusive"
    raise ValueError(f"unknown rule {c.rule!r}")


def _c(
    id: str, what: str, paper: Any, metric: str, rule: str, tol: float | None = None, text: str = ""
) -> Claim:
    return Claim(id, what, paper, metric, rule, tol, text)


_TIME = (
    "relative change of the mean wall seconds until solved over seeds, vs traditional, paired by seed "
    "(unsolved runs: at the budget)"
)
_MAZES = ("10", "15", "20")
_LAZY = (-0.4779, -0.4748, -0.4546)
_NOREP = (-0.0983, -0.0732, -0.0724)
_COMB = (-0.5577, -0.5205, -0.5232)
_RANDOM = (13258, 24435, 36850)
_REPEAT = (4027, 7763, 11839)
_PCT = (0.3037, 0.3177, 0.3213)

_claims: list[Claim] = [
    _c(
        "setup.mazes",
        "maze size / obstacles",
        "10x10:9,15x15:27,20x20:52",
        "mazes of the run set",
        "config",
        text="10×10 / 9, 15×15 / 27, 20×20 / 52",
    ),
    _c("setup.actions", "actions", "up,down,left,right", "action set", "config"),
    _c(
        "setup.net",
        "network",
        "2-10-10-4",
        "layer sizes",
        "config",
        text="input 2×10, hidden 10×10, output 10×4",
    ),
    _c("table1.lr", "learning rate", 0.01, "config", "config"),
    _c("table1.gamma", "discount", 0.9, "config", "config"),
    _c("table1.eps", "ε-greedy exploration", 0.1, "probability of a random action", "config"),
    _c("table1.batch", "mini-batch", 32, "config", "config"),
    _c("table1.memory", "replay memory", 5000, "config", "config"),
    _c("table1.rewards", "rewards wall / obstacle / goal", "-1/-1/5", "config", "config"),
    _c("setup.runs", "repetitions", 10, "seeds per case", "config", text="every case 10 times"),
    _c(
        "fig4.threshold",
        "the traditional Q-sum signal levels off; T is set at that level",
        2500.0,
        "T in our units (TD-loss level where the traditional runs settle); verdict: share of runs whose "
        "Q-sum curve settles (>= 80 % reproduced, >= 50 % partly)",
        "boolean",
        text="T = 2500 (paper's units)",
    ),
    _c(
        "fig5.step_sweep",
        "training time falls with N; biggest cut at N = 2; flat beyond N = 6",
        "C1=2,C2=6",
        "three tests per maze: N=2 faster than N=1 (Wilcoxon p < 0.05); the largest drop between consecutive N "
        "is N=1->2; every N >= 6 within 10 % of N=6. All three on every maze: reproduced; the first on every "
        "maze: partly; else not reproduced",
        "boolean",
        text="C1 = 2 (loss > T), C2 = 6 (loss ≤ T)",
    ),
    _c(
        "claim.no_loss",
        "no performance loss (shortest collision-free path as often as traditional)",
        "equivalent",
        "paired TOST over all mazes' seeds, combined vs traditional: success rate (margin 0.2) and "
        "path optimality shortest/final (margin 0.05). Both equivalent: reproduced; one: partly; success "
        "significantly lower by more than the margin: not reproduced; else inconclusive",
        "boolean",
    ),
    _c(
        "claim.scaling",
        "training time grows with maze size",
        "464<828<1296 s",
        "traditional mean wall seconds until solved per maze: strictly increasing and 20x20 > 10x10 with "
        "Wilcoxon p < 0.05: reproduced; increasing only: partly; else not reproduced",
        "boolean",
        text="464 → 828 → 1296 s",
    ),
    _c(
        "fig9.stability",
        "the proposed method trains more stably (smoother Q-sum curve)",
        "more stable",
        "per-seed relative change of the Q-sum curve's normalised total variation after 20 % warm-up, combined "
        "vs traditional: CI < 0 reproduced; CI > 0 not reproduced; else inconclusive",
        "boolean",
    ),
]
for i, mz in enumerate(_MAZES):
    _claims += [
        _c(
            f"fig6.lazy.{mz}",
            f"lazy vs traditional training time, {mz}x{mz}",
            _LAZY[i],
            _TIME,
            "effect",
            0.10,
            f"{_LAZY[i] * 100:.2f} %",
        ),
        _c(
            f"table2.random.{mz}",
            f"random actions, {mz}x{mz}",
            _RANDOM[i],
            "random actions per traditional run (mean over seeds)",
            "ratio",
            2.0,
            str(_RANDOM[i]),
        ),
        _c(
            f"table2.repeat.{mz}",
            f"unnecessary repetitions, {mz}x{mz}",
            _REPEAT[i],
            "random actions leading straight back (s_{t+1} = s_{t-1}) per traditional run",
            "ratio",
            2.0,
            str(_REPEAT[i]),
        ),
        _c(
            f"table2.pct.{mz}",
            f"percentage of repetitions, {mz}x{mz}",
            _PCT[i],
            "repetitions / random actions (A13 definition 1), pooled per run, mean over seeds",
            "value",
            0.05,
            f"{_PCT[i] * 100:.2f} %",
        ),
        _c(
            f"fig7.norep.{mz}",
            f"repetition removal vs traditional training time, {mz}x{mz}",
            _NOREP[i],
            _TIME,
            "effect",
            0.05,
            f"{_NOREP[i] * 100:.2f} %",
        ),
        _c(
            f"fig8.combined.{mz}",
            f"both methods vs traditional training time, {mz}x{mz}",
            _COMB[i],
            _TIME,
            "effect",
            0.10,
            f"{_COMB[i] * 100:.2f} %",
        ),
    ]
_claims += [
    _c(
        "fig6.lazy.mean",
        "lazy vs traditional, average over mazes",
        -0.4691,
        _TIME + "; mean over mazes",
        "effect",
        0.10,
        "-46.91 %",
    ),
    _c(
        "table2.pct.mean",
        "percentage of repetitions, average",
        0.3142,
        "mean of the per-maze percentages",
        "value",
        0.05,
        "31.42 %",
    ),
    _c(
        "fig7.norep.mean",
        "repetition removal, average",
        -0.0813,
        _TIME + "; mean over mazes",
        "effect",
        0.05,
        "-8.13 %",
    ),
    _c(
        "fig8.combined.mean",
        "both methods, average (the headline)",
        -0.5338,
        _TIME + "; mean over mazes",
        "effect",
        0.10,
        "-53.38 %",
    ),
]

#: claim id -> Claim, in the order of claims.md.
CLAIMS: dict[str, Claim] = {c.id: c for c in _claims}
