"""The claims registry: every number of ``shared/paper/claims.md``, its metric, its verdict rule and
its check tolerance, fixed in code *before* any measurement and never tuned afterwards.

An experiment measures (a :class:`Measurement`: our number, its CI and, in ``details``, the
quantities a rule reads); the claim's declared rule turns that into one of :data:`VERDICTS`
(:func:`paper_repro.study.rules.decide`); ``check`` compares a re-run
with committed expectations within the claim's check tolerance (:func:`check_summary` in
``paper_repro.study.check`` reads them from here).

Verdicts: ``reproduced``, ``partly``, ``not reproduced``, ``inconclusive`` (the data cannot say).

The rules that turn a measurement into a verdict (``Claim.rule``) are in
:mod:`paper_repro.study.rules`; the seeds T is calibrated on and the control arms are the
protocol's (:mod:`paper_repro.study.scales`).

Every training-time claim is read three ways (:data:`READINGS`): ``wall`` seconds (the paper's
reading, machine-dependent; the bare ``<id>``), ``modelled`` seconds (``<id>.modelled``: Σ count ×
unit cost with the committed unit costs, deterministic, checked strictly by CI) and ``rmst``, the
restricted mean modelled time to solve under censoring (``<id>.rmst``); :func:`reading_id` spells
the id of a claim under a reading.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

from paper_repro.core.jsonsafe import json_safe
from paper_repro.study.scales import CONTROLS, MAZE_KEYS

__all__ = [
    "AA_ENDPOINTS",
    "BORDERLINE",
    "CLAIMS",
    "COUNT_KEYS",
    "INFORMATIVE_SUCCESS",
    "MONTE_CARLO_SEEDS",
    "NOT_INFORMATIVE",
    "NO_LOSS_FAMILIES",
    "POOLED_CLAIMS",
    "READINGS",
    "READING_SUFFIXES",
    "SB3_COMPARISONS",
    "SENSITIVITY",
    "TIMING_NOISE",
    "TUNING_GRID",
    "VERDICTS",
    "VS_TUNED",
    "WHY_MARGIN",
    "Claim",
    "Measurement",
    "follow_factor",
    "reading_id",
    "sb3_claims",
]

VERDICTS = ("reproduced", "partly", "not reproduced", "inconclusive")

# -- the primary endpoints' protocol (register A54-A57), declared before any run that measures them --
#: Compute is read as cost-weighted counts: env steps + ρ × updates, in env-step units (acting,
#: storing and asking the schedule cost one unit a step; one update costs ρ). ρ = 2: the paper's own
#: setting (TensorFlow 1 on an i3-2100; its numbers imply ρ ≈ 1.5-2.2, ``experiments/cost_ratio.py``);
#: ρ = 32: a compiled trainer like this one (its committed unit costs give ≈ 33) or SB3 (≈ 22).
RHOS: dict[str, float] = {"rho2": 2.0, "rho32": 32.0}
#: The equal-compute horizon of a maze: what the traditional arm's budget costs, its env steps B (the
#: scale's ``max_env_steps``: 300,000 at full scale) and the updates it makes in them, one a step after
#: C3 stored transitions (B - C3 = 299,800): H(ρ) = B + ρ (B - C3).
#: The arms followed to the horizon (lazy, combined, the yoked control) get ``FOLLOW_FACTOR`` × B env
#: steps, and ``FOLLOW_FACTOR`` × the episode budget (``max_episodes``): training at least once every 6
#: steps after C3, a run makes B - C3 updates by 6 B steps, and so reaches every horizon (updates,
#: ρ = 2, ρ = 32) before those caps bind (checked for every run: ``details.horizon_reached``; the
#: episode budget was scaled too after the first full run showed it binding, see REPRODUCE.md).
FOLLOW_FACTOR = 6
#: The grid the tuned fixed schedule's N* is chosen from (register A73), declared before its runs.
TUNING_GRID: tuple[int, ...] = (1, 2, 3, 4, 6, 8, 12)


def follow_factor(train_every: int = 1) -> int:
    """The env-step and episode caps, in multiples of the scale's, of an arm followed to the horizon
    (A54, A73): :data:`FOLLOW_FACTOR`, or N for a fixed interval N above it (a fixed N makes B - C3
    updates in N B env steps, and so reaches every horizon)."""
    return max(FOLLOW_FACTOR, int(train_every))


#: The equivalence margin of the yoked contrast and the why (register A74): a relative change of the
#: restricted mean compute to solve inside (-WHY_MARGIN, +WHY_MARGIN) is no difference worth the name.
WHY_MARGIN = 0.15
#: The power the why scale is sized for, and the power the printed minimum detectable effect has (A74, A75).
WHY_POWER = 0.80
#: The paper's fixed schedule: a fixed number of training episodes (Morvan's loop runs 300; A11).
FIXED_EPISODES = 300
#: Family-wise error rate of each primary family (Holm within the family; register A56).
FAMILY_ALPHA = 0.05
#: The bootstrap seeds every bootstrap-decided label is repeated under (register A64): a label is
#: definite only when all of them give it, else it reads ``borderline``; the committed estimate and
#: intervals are those of the first seed. Each bootstrap draws ``Protocol.n_resamples`` resamples.
MONTE_CARLO_SEEDS: tuple[int, ...] = tuple(range(20))
BORDERLINE = "borderline"
#: A no-loss label needs the traditional arm to succeed: where it succeeds in fewer than this share of
#: a maze's seeds, the maze's no-loss label is ``not informative`` (and so is a mean over mazes that
#: includes it; register A67).
INFORMATIVE_SUCCESS = 0.25
NOT_INFORMATIVE = "not informative"
#: The secondary readings of endpoint (a) every primary compute claim carries (register A66):
#: reading -> the restriction tau as a share of the horizon H (None: not a restricted mean).
SENSITIVITY: dict[str, float | None] = {
    "tau_0.1H": 0.1,
    "tau_0.25H": 0.25,
    "km_median_ratio": None,
    "both_solved_ratio": None,
}
#: Power (``experiments/power.py`` on a pilot, ``pooling`` on both seed sets): a size label needs a
#: 95 % CI half-width of at most this (the tolerance's scale, fractions), and a claim that needs more
#: seeds per maze than :data:`AFFORDABLE_SEEDS_PER_MAZE` to settle is one no affordable n settles
#: (500 seeds per maze: about a day of the 2-core machine this package is built on).
POWER_TARGET_HALF_WIDTH = 0.10
AFFORDABLE_SEEDS_PER_MAZE = 500

# -- the classic-control study (``experiments/beyond_classic_control.py``; rule A43: ``verdicts.transfers``)
#: Its sanity bar: the zoo arm must reach CartPole-v1's threshold in at least this share of seeds.
CLASSIC_SANITY_ENV, CLASSIC_SANITY_MIN_SHARE = "CartPole-v1", 0.7
#: Tolerances of its ``--expect`` check: counts are deterministic given the numerics; returns and T
#: may move with the floating-point rounding of another CPU (a different lazy switch point changes
#: them). ``return_abs`` is in units of the env's |reward threshold|.
CLASSIC_TOLERANCE = {"updates_rel": 0.05, "T_rel": 0.25, "return_abs": 0.25}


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
    params: tuple[tuple[str, float], ...] = ()
    """The rule's parameters (margins, levels), declared with the claim."""
    unit: str = ""
    """``%``: the number is a fraction shown as a percentage."""
    check_tol: float | None = None
    """How far a re-run's number may move from the committed one before ``check`` fails; None:
    the claim's ``tolerance`` (exact equality where that is None too)."""
    check_relative: bool = False
    """``check_tol`` is relative to the committed number."""
    timing: bool = False
    """The number is computed from wall-clock times (see :data:`TIMING_NOISE`)."""
    family: str | None = None
    """The family Holm's correction runs within (:data:`PRIMARY_FAMILIES`, or ``ctrl.aa``, A72). None: a
    claim labelled on its own (the yoked control and the why are labelled by their 95 % CI, A74)."""

    @property
    def primary(self) -> bool:
        return self.family in PRIMARY_FAMILIES

    def param(self, name: str) -> float:
        return dict(self.params)[name]


@dataclass
class Measurement:
    """Our number for one claim: the point estimate, its CI, n, and what the rule reads."""

    claim: str
    ours: float | str | None
    ci_low: float | None = None
    ci_high: float | None = None
    n: int | None = None
    mde: float | None = None
    verdict: str | None = None  # set by decide()
    details: dict[str, Any] = field(default_factory=dict)
    direction: str | None = None  # set by decide() (secondary) or decide_families() (primary)
    size: str | None = None
    equivalence: str | None = None  # the no-loss claims' label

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
            "primary": c.primary,
            "family": c.family,
            "direction": self.direction,
            "size": self.size,
            "equivalence": self.equivalence,
            "details": json_safe(self.details),
        }


# -- check tolerances -------------------------------------------------------------------------------
#: ``check --timing counts``: how far a timing claim's number may move (absolute, in fractions;
#: relative for claims with ``check_relative``). Declared from two back-to-back quick runs on one
#: idle 2-core machine, which differed by up to 0.23 on these claims (REPRODUCE.md).
TIMING_NOISE = 0.5
#: The deterministic counts behind a timing claim, compared exactly under ``--timing counts``.
COUNT_KEYS = frozenset(
    {
        "success_rate",
        "median_updates",
        "median_env_steps",
        "updates_change_of_mean",
        "env_steps_change_of_mean",
    }
)


# -- the registry -----------------------------------------------------------------------------------
_TIME = (
    "relative change of the mean wall seconds until solved over seeds, vs traditional, paired by seed "
    "(unsolved runs: at the budget)"
)
_MAZES = MAZE_KEYS
_LAZY = (-0.4779, -0.4748, -0.4546)
_NOREP = (-0.0983, -0.0732, -0.0724)
_COMB = (-0.5577, -0.5205, -0.5232)
_RANDOM = (13258, 24435, 36850)
_REPEAT = (4027, 7763, 11839)
_PCT = (0.3037, 0.3177, 0.3213)


def _setting(
    id: str, what: str, paper: Any, metric: str = "config", rule: str = "config", text: str = ""
) -> Claim:
    return Claim(id, what, paper, metric, rule, paper_text=text)


def _time(id: str, what: str, paper: float, tol: float, mean: bool = False) -> Claim:
    metric = _TIME + ("; mean over mazes" if mean else "")
    return Claim(id, what, paper, metric, "effect", tol, f"{paper * 100:.2f} %", unit="%", timing=True)


_claims: list[Claim] = [
    _setting(
        "setup.mazes",
        "maze size / obstacles",
        "10x10:9,15x15:27,20x20:52",
        "mazes of the run set",
        "subset",
        "10×10 / 9, 15×15 / 27, 20×20 / 52",
    ),
    _setting("setup.actions", "actions", "up,down,left,right", "action set"),
    _setting(
        "setup.net", "network", "2-10-10-4", "layer sizes", text="input 2×10, hidden 10×10, output 10×4"
    ),
    _setting("table1.lr", "learning rate", 0.01),
    _setting("table1.gamma", "discount", 0.9),
    _setting("table1.eps", "ε-greedy exploration", 0.1, "probability of a random action"),
    _setting("table1.batch", "mini-batch", 32),
    _setting("table1.memory", "replay memory", 5000),
    _setting("table1.rewards", "rewards wall / obstacle / goal", "-1/-1/5"),
    _setting("setup.runs", "repetitions", 10, "seeds per case", "count", "every case 10 times"),
    Claim(
        "fig4.threshold",
        "the traditional Q-sum signal levels off; T is set at that level",
        2500.0,
        "T in our units (TD-loss level where the traditional runs of the calibration seeds settle, "
        "CALIBRATION_SEEDS, disjoint from the evaluation seeds); verdict: share of those runs whose Q-sum "
        "curve settles",
        "share",
        paper_text="T = 2500 (paper's units)",
        params=(("reproduced_at", 0.8), ("partly_at", 0.5)),
        check_tol=0.5,  # relative: T within ±50 % of the committed T
        check_relative=True,
    ),
    Claim(
        "fig5.step_sweep",
        "training time falls with N; biggest cut at N = 2; flat beyond N = 6",
        "C1=2,C2=6",
        "three tests per maze: N=2 faster than N=1 (Wilcoxon p < 0.05); the largest drop between consecutive N "
        "is N=1->2; every N >= 6 within 10 % of N=6; ours: mean over mazes of time(N=2)/time(N=1) - 1",
        "step_sweep",
        paper_text="C1 = 2 (loss > T), C2 = 6 (loss ≤ T)",
        params=(("alpha", 0.05), ("flat_within", 0.10)),
        unit="%",
        check_tol=0.10,
        timing=True,
    ),
    Claim(
        "claim.no_loss",
        "no performance loss (shortest collision-free path as often as traditional)",
        "equivalent",
        "paired TOST over all mazes' seeds, combined vs traditional: success rate (margin 0.2) and "
        "path optimality shortest/final (margin 0.05); ours: success rate difference",
        "equivalence",
        params=(("success_margin", 0.2), ("optimality_margin", 0.05)),  # 2 of 10 seeds; 5 % longer path
        check_tol=0.20,
    ),
    Claim(
        "claim.scaling",
        "training time grows with maze size",
        "464<828<1296 s",
        "traditional mean wall seconds until solved per maze: strictly increasing and 20x20 > 10x10 with "
        "Wilcoxon p < 0.05; ours: mean time 20x20 / mean time 10x10",
        "increasing",
        paper_text="464 → 828 → 1296 s",
        params=(("alpha", 0.05),),
        check_tol=0.5,  # relative: ratio 20x20 / 10x10 time
        check_relative=True,
        timing=True,
    ),
    Claim(
        "fig9.stability",
        "the proposed method trains more stably (smoother Q-sum curve)",
        "more stable",
        "per-seed relative change of the Q-sum curve's normalised total variation after 20 % warm-up, combined "
        "vs traditional",
        "ci_below_zero",
        unit="%",
        check_tol=0.25,
    ),
]
for i, mz in enumerate(_MAZES):
    _claims += [
        _time(f"fig6.lazy.{mz}", f"lazy vs traditional training time, {mz}x{mz}", _LAZY[i], 0.10),
        Claim(
            f"table2.random.{mz}",
            f"random actions, {mz}x{mz}",
            _RANDOM[i],
            "random actions per traditional run (mean over seeds)",
            "ratio",
            2.0,
            str(_RANDOM[i]),
        ),
        Claim(
            f"table2.repeat.{mz}",
            f"unnecessary repetitions, {mz}x{mz}",
            _REPEAT[i],
            "random actions leading straight back (s_{t+1} = s_{t-1}) per traditional run",
            "ratio",
            2.0,
            str(_REPEAT[i]),
        ),
        Claim(
            f"table2.pct.{mz}",
            f"percentage of repetitions, {mz}x{mz}",
            _PCT[i],
            "repetitions / random actions (A13 definition 1), pooled per run, mean over seeds",
            "value",
            0.05,
            f"{_PCT[i] * 100:.2f} %",
            unit="%",
        ),
        _time(
            f"fig7.norep.{mz}", f"repetition removal vs traditional training time, {mz}x{mz}", _NOREP[i], 0.05
        ),
        _time(f"fig8.combined.{mz}", f"both methods vs traditional training time, {mz}x{mz}", _COMB[i], 0.10),
    ]
_claims += [
    _time("fig6.lazy.mean", "lazy vs traditional, average over mazes", -0.4691, 0.10, mean=True),
    Claim(
        "table2.pct.mean",
        "percentage of repetitions, average",
        0.3142,
        "mean of the per-maze percentages",
        "value",
        0.05,
        "31.42 %",
        unit="%",
    ),
    _time("fig7.norep.mean", "repetition removal, average", -0.0813, 0.05, mean=True),
    _time("fig8.combined.mean", "both methods, average (the headline)", -0.5338, 0.10, mean=True),
]

# -- the other readings of every training-time claim (deconfounding and survival issues) ---------------
#: Reading -> what the claim's number is computed from. ``wall`` is the paper's reading (the training
#: clock); ``modelled`` is Σ count × unit cost with the committed unit costs (deterministic, so CI
#: checks it strictly); ``rmst`` is the restricted mean of the modelled time to solve under
#: right-censoring (Kaplan-Meier; capped runs are censored at the budget).
READINGS: dict[str, str] = {
    "wall": "wall seconds until solved (the training clock, machine-dependent)",
    "modelled": "modelled training seconds (Σ count × unit cost, expectations/unit_costs.json; the "
    "episode-end check excluded)",
    "rmst": "restricted mean modelled seconds to solve (area under the Kaplan-Meier curve of P(not yet "
    "solved) up to tau = the longest modelled time both arms' runs reach on that maze; capped runs censored)",
}
#: Reading -> what it appends to a claim id. The wall reading's claims keep the bare id, the one the
#: paper's claims list and every committed summary use.
READING_SUFFIXES: dict[str, str] = {"wall": "", "modelled": ".modelled", "rmst": ".rmst"}
assert READING_SUFFIXES.keys() == READINGS.keys()


def reading_id(cid: str, reading: str) -> str:
    """The id of claim ``cid`` under ``reading`` (a key of :data:`READINGS`)."""
    return cid + READING_SUFFIXES[reading]


def _reading(c: Claim, reading: str) -> Claim:
    metric = c.metric.replace("wall seconds until solved", READINGS[reading])
    if reading == "rmst":
        metric = (
            "relative change of the " + READINGS[reading] + ", vs traditional, paired bootstrap over seeds"
        )
        metric += "; mean over mazes" if c.id.endswith(".mean") else ""
    return replace(
        c, id=reading_id(c.id, reading), what=f"{c.what} ({READINGS[reading].split(' (')[0]})", metric=metric,
        timing=False,
    )  # fmt: skip


#: The Fig 6/7/8 claims, each read three ways.
TIME_CLAIMS = tuple(c.id for c in _claims if c.rule == "effect" and c.timing)
_claims += [_reading(c, reading) for c in _claims if c.id in TIME_CLAIMS for reading in ("modelled", "rmst")]
_claims += [
    replace(
        c,
        id=reading_id(c.id, "modelled"),
        what=f"{c.what} (modelled seconds)",
        metric=c.metric + "; on the modelled training seconds",
        timing=False,
        check_tol=c.check_tol,
    )
    for c in list(_claims)
    if c.id in ("fig5.step_sweep", "claim.scaling")
]

# -- matched controls: is it the adaptivity, or just fewer updates? -------------------------------------
_CTRL = (
    "relative change of the mean modelled training seconds until solved, {method} vs the control arm, paired "
    "by seed; updates to solve and success rates in the details. reproduced: the adaptive schedule is faster "
    "(CI below 0); not reproduced: the control is faster (CI above 0) or the two are equivalent (CI inside "
    "±tolerance: the adaptivity buys nothing at that replay ratio); else inconclusive"
)
for name, (what, method, _) in CONTROLS.items():
    for mz in (*_MAZES, "mean"):
        _claims.append(
            Claim(
                f"ctrl.{name}.{mz}",
                f"{what}, {mz + 'x' + mz if mz != 'mean' else 'average over mazes'}",
                "adaptive faster",
                _CTRL.format(method=method),
                "superiority",
                0.10,
                "adaptive faster (implied)",
                unit="%",
            )
        )

# -- the primary endpoints (register A54-A57) ---------------------------------------------------------
#: The three comparisons every primary family makes, against the traditional method, with the paper's
#: per-maze and average time changes (Figs 6-8) and the size tolerances of the time claims above.
PRIMARY_METHODS: dict[str, tuple[tuple[float, ...], float, float]] = {
    "lazy": (_LAZY, -0.4691, 0.10),
    "norep": (_NOREP, -0.0813, 0.05),
    "combined": (_COMB, -0.5338, 0.10),
}
#: Endpoint -> (what, metric, whether the paper's time change is its size reference).
PRIMARY_ENDPOINTS: dict[str, tuple[str, str, bool]] = {
    **{
        f"compute.{r}": (
            f"compute to solve at equal compute (ρ = {RHOS[r]:g})",
            f"relative change of the restricted mean compute to solve, env steps + {RHOS[r]:g} × updates "
            "until solved, every arm followed to the horizon = what the traditional arm's 300,000 steps cost "
            "(tau = the horizon; a run not solved within it counts the horizon), vs traditional, paired by seed",
            True,
        )
        for r in RHOS
    },
    "episodes300.rho2": (
        "compute of the paper's fixed schedule, 300 episodes (ρ = 2)",
        "relative change of the mean compute (env steps + 2 × updates) of the first 300 training episodes, "
        "vs traditional, paired by seed",
        True,
    ),
    "updates": (
        "updates to solve (machine-free)",
        "relative change of the restricted mean updates until solved (tau = 299,800, the traditional arm's "
        "updates in its budget), vs traditional, paired by seed",
        False,
    ),
    "env_steps": (
        "env steps to solve (machine-free)",
        "relative change of the restricted mean env steps until solved (tau = 300,000), vs traditional, "
        "paired by seed",
        False,
    ),
    "no_loss300": (
        "no performance loss after the fixed schedule",
        "difference of the success rates (the greedy path from the start is a shortest one) after 300 "
        "training episodes, method minus traditional, paired by seed; equivalence: no loss beyond the margin",
        False,
    ),
    "no_loss_h": (
        "no performance loss at equal compute",
        "difference of the success rates within the equal-compute horizon (solved, the declared A12 rule, "
        "before env steps + 2 × updates reach what the traditional arm's 300,000 steps cost; every arm "
        "followed to it), method minus traditional, paired by seed; equivalence: no loss beyond the margin",
        False,
    ),
}
#: The families whose equivalence label reads "no performance loss" (A57, A67).
NO_LOSS_FAMILIES = ("no_loss300", "no_loss_h")
#: The no-loss margin of each maze: a loss of one run in ten (register A57).
NO_LOSS_MARGIN = 0.10
#: The tuned fixed schedule's families (A73): per ρ, comparison -> (what, treatment arm, baseline arm):
#: each on endpoint (a) at that ρ, the fixed arms at that maze's and ρ's N*.
VS_TUNED: dict[str, tuple[str, str, str]] = {
    "lazy": ("lazy vs the tuned fixed interval N*", "lazy", "fixed"),
    "combined": ("combined vs no repetition at the tuned N*", "combined", "norep_fixed"),
    "norep": ("no repetition at N* vs the tuned fixed interval N*", "norep_fixed", "fixed"),
}
VS_TUNED_FAMILIES = tuple(f"vs_tuned.{r}" for r in RHOS)
#: The families Holm corrects within: one per endpoint (12 claims each: 3 methods × 3 mazes + means),
#: and one per ρ of the tuned fixed schedule (A73).
PRIMARY_FAMILIES = (*PRIMARY_ENDPOINTS, *VS_TUNED_FAMILIES)
for endpoint, (what, metric, sized) in PRIMARY_ENDPOINTS.items():
    for method, (per_maze, mean, tol) in PRIMARY_METHODS.items():
        for i, mz in enumerate((*_MAZES, "mean")):
            where = f"{mz}x{mz}" if mz != "mean" else "average over mazes"
            paper = (per_maze[i] if mz != "mean" else mean) if sized else None
            no_loss = endpoint in NO_LOSS_FAMILIES
            _claims.append(
                Claim(
                    f"primary.{endpoint}.{method}.{mz}",
                    f"{method} vs traditional: {what}, {where}",
                    "no loss" if no_loss else paper,
                    metric + ("; mean over mazes (stratified bootstrap over every seed)" if mz == "mean" else ""),
                    "interval",
                    tol if paper is not None else None,
                    (f"{paper * 100:.2f} %" if paper is not None else "") if not no_loss else "no loss",
                    params=(("margin", NO_LOSS_MARGIN),) if no_loss else (),
                    unit="%",
                    check_tol=1e-9,  # counts only: deterministic
                    check_relative=True,
                    family=endpoint,
                )
            )

# -- the tuned fixed schedule at equal compute (register A73) -------------------------------------------
for _r, _rho in RHOS.items():
    for comp, (what, _t, _b) in VS_TUNED.items():
        for mz in (*_MAZES, "mean"):
            where = f"{mz}x{mz}" if mz != "mean" else "average over mazes"
            _claims.append(
                Claim(
                    f"primary.vs_tuned.{_r}.{comp}.{mz}",
                    f"{what}: compute to solve at equal compute (ρ = {_rho:g}), {where}",
                    None,
                    f"relative change of the restricted mean compute to solve (env steps + {_rho:g} × updates, "
                    "every arm followed to the horizon), vs the fixed arms at N* = the best interval of the "
                    "declared grid on the set's tuning seeds at that ρ (A73), paired by seed"
                    + ("; mean over mazes (stratified bootstrap over every seed)" if mz == "mean" else ""),
                    "interval",
                    unit="%",
                    check_tol=1e-9,
                    check_relative=True,
                    family=f"vs_tuned.{_r}",
                )
            )

# -- the A/A control (register A72): traditional against traditional on other streams -----------------
#: The endpoints the A/A control reads: every primary endpoint.
AA_ENDPOINTS: tuple[str, ...] = tuple(PRIMARY_ENDPOINTS)
for endpoint in AA_ENDPOINTS:
    for mz in ("10", "15"):
        no_loss = endpoint in NO_LOSS_FAMILIES
        _claims.append(
            Claim(
                f"ctrl.aa.{endpoint}.{mz}",
                f"A/A control: traditional on other exploration and replay streams vs traditional: "
                f"{PRIMARY_ENDPOINTS[endpoint][0]}, {mz}x{mz}",
                "no loss" if no_loss else None,
                PRIMARY_ENDPOINTS[endpoint][1].replace("vs traditional", "vs traditional on the seed's own streams"),
                "interval",
                None,
                "expected: undetermined" + ("; no loss" if no_loss else ""),
                params=(("margin", NO_LOSS_MARGIN),) if no_loss else (),
                unit="%",
                check_tol=1e-9,
                check_relative=True,
                family="ctrl.aa",
            )
        )

# -- the sensitivity row of the calibration (register A71): lazy at the set's pooled T ------------------
for _r, _rho in RHOS.items():
    for mz in (*_MAZES, "mean"):
        _claims.append(
            Claim(
                f"sens.pooled_T.{_r}.lazy.{mz}",
                f"lazy at T fixed to the set's pooled calibration vs traditional (ρ = {_rho:g}), "
                f"{mz + 'x' + mz if mz != 'mean' else 'average over mazes'}",
                None,
                f"relative change of the restricted mean compute to solve (env steps + {_rho:g} × updates, to the "
                "horizon), lazy at the set's pooled T vs traditional, paired by seed; labelled by its 95 % CI",
                "interval95",
                unit="%",
                check_tol=1e-9,
                check_relative=True,
            )
        )

# -- the yoked control (register A55): is it the adaptivity, at exactly lazy's rate? -----------------
_YOKED = (
    "relative change of the restricted mean compute to solve (env steps + {rho:g} × updates, to the "
    "horizon), lazy vs a fixed-rate arm trained at that seed's lazy run's realised updates per env step "
    "(schedules.Rate), paired by seed; details.rate_ratio = the control's realised rate / lazy's"
)
for _r, _rho in RHOS.items():
    for mz in (*_MAZES, "mean"):
        _claims.append(
            Claim(
                f"ctrl.yoked.{_r}.{mz}",
                f"lazy vs the yoked fixed-rate control ({_r}), {mz + 'x' + mz if mz != 'mean' else 'average over mazes'}",
                "adaptive faster",
                _YOKED.format(rho=_rho),
                "yoked",
                WHY_MARGIN,
                "adaptive faster (implied)",
                unit="%",
                check_tol=1e-9,
                check_relative=True,
            )
        )

# -- the why, as a dose-response (register A68) ---------------------------------------------------------
#: The T factors of the dose-response and their names in claim ids (factor 1: the primary followed arm).
WHY_POINTS: dict[str, float] = {"half": 0.5, "one": 1.0, "double": 2.0}
_WHY = (
    "relative change of the restricted mean compute to solve (env steps + {rho:g} × updates, to the horizon) "
    "on {maze}, lazy at {factor:g} × the calibrated T vs its yoked control (a fixed rate at each lazy run's "
    "realised updates per env step), paired by seed; decrease: the adaptive schedule solves on less compute "
    "than a fixed schedule at its own rate"
)
for _r, _rho in RHOS.items():
    for _name, _f in WHY_POINTS.items():
        _claims.append(
            Claim(
                f"why.{_r}.{_name}",
                f"the why: lazy at T × {_f:g} vs its yoked control ({_r}), 15x15",
                "adaptive faster",
                _WHY.format(rho=_rho, maze="15x15", factor=_f),
                "yoked",
                WHY_MARGIN,
                "adaptive faster (implied)",
                unit="%",
                check_tol=1e-9,
                check_relative=True,
            )
        )

#: claim id -> Claim, in the order of claims.md (then the other readings, the controls, the primary
#: endpoints, the why).
CLAIMS: dict[str, Claim] = {c.id: c for c in _claims}
#: The claims ``pool`` analyses over both seed sets and puts in the replication check (A58, A68, A71,
#: A72): the primary ones, the yoked control, the why, the pooled-T sensitivity row and the A/A control.
POOLED_CLAIMS = tuple(
    cid for cid, c in CLAIMS.items() if c.primary or c.rule in ("yoked", "interval95") or c.family == "ctrl.aa"
)

# -- the Stable-Baselines3 study (experiments/beyond_sb3.py; register A59-A61), declared before its runs --
# Not claims of the paper: does Algorithm 1's schedule, put into SB3's own DQN by
# ``paper_repro.integrations.sb3.LazyTrainFreq``, save wall time against RL Zoo's tuned DQN without losing return,
# and is it the adaptivity or the fewer updates (the rate arm)? Kept out of :data:`CLAIMS` (the paper's
# registry and its checks); decided by :func:`sb3_labels` from where an interval lies, never from a
# point estimate. One family per comparison: its claims are the scale's envs, every CI at the
# Bonferroni level over them (``verdicts.bonferroni_level(len(envs), SB3_ALPHA)``).
#: Family-wise error rate of each SB3 comparison over the envs.
SB3_ALPHA = 0.05
#: The rate arm is matched to lazy when the CI of its relative change of updates (rate vs lazy, paired
#: by seed) lies within ± this (A61): a tenth of lazy's updates.
SB3_RATE_TOLERANCE = 0.10
#: comparison -> (what, metric, label rule, centre of the direction label). ``direction``: the CI of
#: the effect minus the centre below 0 "decrease", above "increase", else "undetermined" (for
#: P(improvement), centre 0.5: "increase" = lazy's final returns higher); ``match``: "matched" /
#: "not matched" / "undetermined" against ± SB3_RATE_TOLERANCE (verdicts.match), beside its direction.
SB3_COMPARISONS: dict[str, tuple[str, str, str, float]] = {
    "updates.lazy_vs_zoo": (
        "lazy vs zoo: gradient updates over the budget",
        "relative change of the mean updates over the zoo budget, lazy vs zoo, paired by seed (BCa)",
        "direction", 0.0,
    ),
    "wall.lazy_vs_zoo": (
        "lazy vs zoo: training wall seconds over the budget",
        "relative change of the mean training wall seconds (evaluations off the clock, one interleaved "
        "sweep, one torch thread per worker) over the zoo budget, lazy vs zoo, paired by seed (BCa)",
        "direction", 0.0,
    ),
    "final.lazy_vs_zoo": (
        "lazy vs zoo: final return",
        "P(lazy > zoo) of the final evaluation's mean return (rliable probability of improvement, "
        "independent stratified bootstrap)",
        "direction", 0.5,
    ),
    "wall.lazy_vs_rate": (
        "lazy vs rate: training wall seconds over the budget",
        "relative change of the mean training wall seconds over the zoo budget, lazy vs rate, paired by seed",
        "direction", 0.0,
    ),
    "final.lazy_vs_rate": (
        "lazy vs rate: final return (is it the adaptivity?)",
        "P(lazy > rate) of the final evaluation's mean return (rliable probability of improvement)",
        "direction", 0.5,
    ),
    "rate_match": (
        "rate vs lazy: the control's updates",
        "relative change of the mean updates over the budget, rate vs lazy, paired by seed (BCa); "
        "realised rate ratio = rate's updates per learning-phase step / lazy's, in the details",
        "match", 0.0,
    ),
}  # fmt: skip
#: ``--expect`` tolerances of the committed SB3 expectations: counts and T move only with the
#: floating-point rounding of another CPU (a lazy switch at another step), returns with it too.
SB3_CHECK_TOLERANCE = {"updates_rel": 0.05, "T_rel": 0.25, "return_abs": 0.25}  # return_abs: x |threshold|


def sb3_claims(envs: tuple[str, ...] | list[str]) -> dict[str, Claim]:
    """The SB3 study's claims over ``envs``: ``sb3.<comparison>.<env>``."""
    out = {}
    for comp, (what, metric, rule, centre) in SB3_COMPARISONS.items():
        for env in envs:
            cid = f"sb3.{comp}.{env}"
            tol = SB3_RATE_TOLERANCE if rule == "match" else None
            out[cid] = Claim(cid, f"{what}, {env}", None, metric, f"sb3_{rule}", tol, params=(("centre", centre),))
    return out
