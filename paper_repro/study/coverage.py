"""The measured coverage of the package's own intervals: a simulation study declared before it ran
(register A76).

The population is a plasmode: per maze, the committed per-seed pairs (restricted values of the
baseline and the treatment arm, NaN pairs dropped) of both powered sets of a primary compute claim
(``expectations/powered.json`` and ``powered_b.json``), concatenated. A simulated data set draws the
pooled number of pairs of each maze with replacement from it and gives each seed a calibration
deviation ``z ~ N(0, 1)``: its treatment value ``t < H`` becomes ``min(t e^{beta z}, H)`` (a value at
the horizon ``H`` stays there). The designs share ``z`` differently: ``complete`` one per seed (the
complete algorithm, Jordan et al. 2020: every evaluation seed its own calibration), ``draws5`` one per
cluster of the seeds with one index mod 5 (the five calibration draws of register A65), ``fixed`` one
per maze (T held fixed per set).

The estimand is ``theta_m(beta) = E[min(t e^{beta z}, H)] / E[b] - 1`` over the population and z (the
lognormal partial expectation in closed form, :func:`partial_expectation`), and the mean over mazes;
for ``fixed`` also the conditional one at that data set's z (:func:`conditional_theta`). The
procedures are the package's own code: ``endpoints.paired_claim`` and ``stats.resampling.bootstrap``
of ``paired_change``, per maze and over mazes (strata = mazes, each its own group, as
``study.primary`` builds ``.mean``): P1 without draws (the stratified bootstrap of seed pairs), P2 with
the cluster labels as draws (the two-level bootstrap), P3 = P1's code on ``fixed`` data; P4 (register
A78, declared after P1's result) the BCa interval on P1's resamples (``bootstrap(..., method="bca")``),
on P1's very data sets (P1's data streams), with P1's percentile intervals read off the same resamples
recorded beside it as a check. Percentile (P4: BCa) CIs at 95 % and at the family level
``1 - 0.05 / 12``; coverage with its Monte-Carlo standard error ``sqrt(c (1 - c) / N)``. The
family-wise error: the twelve ``primary.compute.rho2.*`` claims on data whose pairs' arms a fair coin
swaps (theta = 0 for each), labelled by ``rules.family_labels``.

:func:`run_study` runs it all (``experiments/coverage_study.py``, ``nox -s coverage``); data come from
``Generator(SeedSequence(seed))`` spawned per scenario, the bootstrap of data set ``j`` has seed ``j``,
so a record depends on the parameters alone (not on the number of worker processes). A run of some
procedures only (``roles``) is merged into a committed record by :func:`merge_records`.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy import special

from paper_repro.stats.resampling import bootstrap, paired_change, percentile_interval
from paper_repro.study.endpoints import PairedClaim, paired_claim
from paper_repro.study.scales import PAPER_MAZES

__all__ = [
    "DESIGNS",
    "CoverageParams",
    "Population",
    "Scenario",
    "conditional_theta",
    "fwer_scenarios",
    "gauss_hermite_expectation",
    "load_populations",
    "merge_records",
    "partial_expectation",
    "run_study",
    "scenarios",
    "simulate",
    "swap_null",
    "theta",
]

#: How the calibration deviations are shared: one per seed, per index-mod-5 cluster, per maze.
DESIGNS = ("complete", "draws5", "fixed")
#: The procedures judged by the declared rules (register A76; P4: A78) and ``info``, judged by none.
ROLES = ("P1", "P2", "P3", "P4", "info")
MAZES = PAPER_MAZES
_IDS = {"10x10": "10", "15x15": "15", "20x20": "20"}
CLAIM_KEYS = (*_IDS.values(), "mean")


@dataclass(frozen=True)
class CoverageParams:
    """The declared study (register A76); the defaults are the declared values."""

    datasets: int = 1000  # register A76: simulated data sets per scenario
    resamples: int = 4999  # register A76: bootstrap resamples per interval
    seed: int = 20261225  # register A76: the data's SeedSequence, spawned per scenario
    endpoints: tuple[str, ...] = ("compute.rho2.lazy", "compute.rho32.lazy")  # register A76: the plasmodes
    betas: tuple[float, ...] = (0.0, 0.5)  # register A76: the calibration effect's scale
    clusters: int = 5  # register A76: draws5's clusters, seed index mod 5
    sizes: tuple[int, ...] = (214, 66, 60)  # register A76: pairs per maze (10x10, 15x15, 20x20), the pooled n
    confidence: float = 0.95  # register A76: the per-claim CI
    alpha: float = 0.05  # register A76: the family's alpha (Holm, and the level 1 - alpha / family_size)
    family_size: int = 12  # register A76: a primary family (3 methods x (3 mazes + mean))
    band: tuple[float, float] = (0.93, 0.97)  # register A76: the 95 % CI's coverage must lie here
    fwer_family: str = "compute.rho2"  # register A76: the swap-null's family
    fwer_methods: tuple[str, ...] = ("lazy", "norep", "combined")  # register A76: its methods
    sets: tuple[str, ...] = ("expectations/powered.json", "expectations/powered_b.json")  # register A76

    def __post_init__(self) -> None:
        if self.datasets < 1 or self.resamples < 1:
            raise ValueError(f"datasets and resamples must be >= 1, got {self.datasets} and {self.resamples}")
        if len(self.sizes) != len(MAZES) or min(self.sizes) < 2:
            raise ValueError(f"sizes must be 3 pair counts >= 2, got {self.sizes}")

    @property
    def family_level(self) -> float:
        return 1.0 - self.alpha / self.family_size


@dataclass(frozen=True)
class Population:
    """One maze's population of seed pairs: restricted baseline and treatment values, their horizon."""

    maze: str
    baseline: np.ndarray
    treatment: np.ndarray
    horizon: float


@dataclass(frozen=True)
class Scenario:
    """One coverage scenario: the plasmode, the effect's scale, the design and the procedure."""

    endpoint: str
    beta: float
    design: str
    procedure: str  # "P1", "P2", "P3", "P4"
    role: str = field(default="")  # the procedure it counts for ("info": reported, judged by no rule)

    @property
    def name(self) -> str:
        return f"{self.endpoint} beta={self.beta:g} {self.design}+{self.procedure}"

    @property
    def two_level(self) -> bool:
        return self.procedure == "P2"

    @property
    def method(self) -> str:
        """The interval read off the resamples: BCa for P4 (register A78), else the percentile one."""
        return "bca" if self.procedure == "P4" else "percentile"

    @property
    def data_of(self) -> Scenario:
        """The scenario whose data sets (data stream) this one runs on: P4 runs on P1's (A78)."""
        return replace(self, procedure="P1", role="P1") if self.procedure == "P4" else self


# ------------------------------------------------------------------------------- the population


def load_populations(
    endpoint: str, root: Path | str, sets: Sequence[str] = CoverageParams.sets
) -> dict[str, Population]:
    """Per maze, the pairs of ``primary.<endpoint>.<maze>`` of every set in ``sets`` (NaN pairs
    dropped), concatenated, with the maze's horizon (``details.horizon``; the same in every set)."""
    root = Path(root)
    docs = [json.loads((root / s).read_text())["claims"] for s in sets]
    out = {}
    for maze, mid in _IDS.items():
        b, t, horizons = [], [], set()
        for claims in docs:
            d = claims[f"primary.{endpoint}.{mid}"]["details"]
            vb, vt = np.asarray(d["values"]["baseline"], float), np.asarray(d["values"]["treatment"], float)
            ok = ~(np.isnan(vb) | np.isnan(vt))
            b.append(vb[ok])
            t.append(vt[ok])
            horizons.add(float(d["horizon"]))
        if len(horizons) != 1:
            raise ValueError(f"{endpoint} {maze}: the sets' horizons differ: {sorted(horizons)}")
        out[maze] = Population(maze, np.concatenate(b), np.concatenate(t), horizons.pop())
    return out


def swap_null(pops: dict[str, Population]) -> dict[str, Population]:
    """The population of pairs whose arms a fair coin swaps: each pair both ways round, so that
    every claim's theta is 0 (the swap-null of the family-wise error)."""
    return {m: Population(m, np.concatenate([p.baseline, p.treatment]), np.concatenate([p.treatment, p.baseline]),
                          p.horizon) for m, p in pops.items()}  # fmt: skip


# ------------------------------------------------------------------------------- the estimand


def _phi(x: np.ndarray) -> np.ndarray:
    return special.ndtr(x)


def partial_expectation(t: np.ndarray, beta: float, horizon: float) -> np.ndarray:
    """``E[min(t e^{beta z}, H)]`` over ``z ~ N(0, 1)`` for values ``t < H`` (a value at or above H
    gives H): the lognormal partial expectation ``t e^{beta^2 / 2} Phi((ln(H/t) - beta^2) / beta) +
    H (1 - Phi(ln(H/t) / beta))``."""
    t = np.asarray(t, dtype=float)
    out = np.minimum(t, horizon)
    if beta == 0.0:
        return out
    below = (t < horizon) & (t > 0)
    k = np.log(horizon / t[below])
    out[below] = (t[below] * math.exp(beta * beta / 2) * _phi((k - beta * beta) / beta)
                  + horizon * (1.0 - _phi(k / beta)))  # fmt: skip
    return out


def gauss_hermite_expectation(fn: Callable[[np.ndarray], np.ndarray], nodes: int = 64) -> np.ndarray:
    """``E[fn(z)]`` over ``z ~ N(0, 1)`` by Gauss-Hermite quadrature (``fn`` maps the node vector to
    ``(..., nodes)`` values)."""
    x, w = np.polynomial.hermite.hermgauss(nodes)
    return np.asarray(fn(math.sqrt(2.0) * x)) @ (w / math.sqrt(math.pi))


def _effect(t: np.ndarray, beta: float, z: np.ndarray | float, horizon: float) -> np.ndarray:
    """A treatment value under the calibration deviation ``z``: ``min(t e^{beta z}, H)`` for ``t < H``."""
    return np.where(t < horizon, np.minimum(t * np.exp(beta * np.asarray(z)), horizon), t)


def theta(pops: dict[str, Population], beta: float) -> dict[str, float]:
    """Per maze id and ``mean``: ``E[min(t e^{beta z}, H)] / E[b] - 1`` over the population and z."""
    out = {_IDS[m]: float(partial_expectation(p.treatment, beta, p.horizon).mean() / p.baseline.mean() - 1.0)
           for m, p in pops.items()}  # fmt: skip
    out["mean"] = float(np.mean([out[_IDS[m]] for m in pops]))
    return out


def conditional_theta(
    pops: dict[str, Population], beta: float, z: dict[str, np.ndarray]
) -> dict[str, np.ndarray]:
    """The estimand given the calibration: per maze id (and ``mean``) the population's change at
    each of the deviations ``z[maze]`` (one per data set), ``E_t[min(t e^{beta z}, H)] / E[b] - 1``."""
    out = {}
    for m, p in pops.items():
        zz = np.asarray(z[m], dtype=float)
        tt = _effect(p.treatment[None, :], beta, zz[:, None], p.horizon)
        out[_IDS[m]] = tt.mean(axis=1) / p.baseline.mean() - 1.0
    out["mean"] = np.mean([out[_IDS[m]] for m in pops], axis=0)
    return out


# ------------------------------------------------------------------------------- the data sets


def _deviations(rng: np.random.Generator, design: str, n: int, clusters: int) -> np.ndarray:
    if design == "complete":
        return rng.standard_normal(n)
    if design == "draws5":
        return rng.standard_normal(clusters)[np.arange(n) % clusters]
    if design == "fixed":
        return np.full(n, rng.standard_normal())
    raise ValueError(f"unknown design {design!r} (known: {', '.join(DESIGNS)})")


def simulate(
    pops: dict[str, Population], beta: float, design: str, params: CoverageParams, rng: np.random.Generator
) -> dict[str, Any]:
    """``params.datasets`` data sets of one design: per maze the drawn pairs ``(N, n)`` of baseline
    and treatment values (the effect applied) and each data set's deviation of its first seed (the
    one z of a ``fixed`` set). Per data set and maze in order: the row indices, then the deviations."""
    b = {m: np.empty((params.datasets, n)) for m, n in zip(MAZES, params.sizes, strict=True)}
    t = {m: np.empty((params.datasets, n)) for m, n in zip(MAZES, params.sizes, strict=True)}
    z0 = {m: np.empty(params.datasets) for m in MAZES}
    for j in range(params.datasets):
        for m, n in zip(MAZES, params.sizes, strict=True):
            p = pops[m]
            idx = rng.integers(0, p.baseline.size, size=n)
            z = _deviations(rng, design, n, params.clusters)
            b[m][j], t[m][j], z0[m][j] = p.baseline[idx], _effect(p.treatment[idx], beta, z, p.horizon), z[0]
    return {"baseline": b, "treatment": t, "z": z0}


def _swap_data(
    pops: dict[str, dict[str, Population]], params: CoverageParams, rng: np.random.Generator
) -> dict[str, Any]:
    """The swap-null's data sets: per maze one draw of seeds (the methods share their baseline runs,
    so a seed's pairs of the three methods go together), then per method a fair coin per pair."""
    out: dict[str, Any] = {meth: {"baseline": {}, "treatment": {}} for meth in pops}
    for meth in pops:
        for m, n in zip(MAZES, params.sizes, strict=True):
            out[meth]["baseline"][m] = np.empty((params.datasets, n))
            out[meth]["treatment"][m] = np.empty((params.datasets, n))
    for j in range(params.datasets):
        for m, n in zip(MAZES, params.sizes, strict=True):
            idx = rng.integers(0, next(iter(pops.values()))[m].baseline.size, size=n)
            for meth, pp in pops.items():
                b, t = pp[m].baseline[idx], pp[m].treatment[idx]
                swap = rng.random(n) < 0.5
                out[meth]["baseline"][m][j] = np.where(swap, t, b)
                out[meth]["treatment"][m][j] = np.where(swap, b, t)
    return out


# ------------------------------------------------------------------------------- the procedures


def claims_of(prefix: str, b: dict[str, np.ndarray], t: dict[str, np.ndarray], draws: dict[str, np.ndarray] | None,
              family_size: int) -> list[PairedClaim]:  # fmt: skip
    """A data set's claims as the package builds them (``study.primary._family``): per maze
    ``paired_claim`` of its stratum, and ``.mean`` over the mazes' strata, each its own group."""
    out, per = [], {}
    for m in MAZES:
        claim, _ = paired_claim(f"{prefix}.{_IDS[m]}", {m: (b[m], t[m])}, draws=None if draws is None else {m: draws[m]},
                                kind="relative", family_size=family_size)  # fmt: skip
        per[m] = claim
        out.append(claim)
    clusters = None if draws is None else {m: c.clusters[m] for m, c in per.items()}  # type: ignore[index]
    out.append(PairedClaim(f"{prefix}.mean", {m: c.pairs[m] for m, c in per.items()}, "relative", clusters,
                           family_size=family_size))  # fmt: skip
    return out


def intervals(
    claims: Sequence[PairedClaim], seed: int, params: CoverageParams, method: str = "percentile"
) -> dict[str, dict[str, Any]]:
    """Per claim its estimate, p-value, 95 % and family-level CIs of ``method`` (percentile, or BCa:
    register A78) under bootstrap ``seed`` (``endpoints.estimate_claims``' bootstrap of each claim:
    ``paired_change`` over its strata). With BCa, ``percentile`` holds the percentile p-value and
    CIs of the same resamples (P1's, the check of A78)."""
    out = {}
    for c in sorted(claims, key=lambda c: c.design()):
        stat = paired_change(c.pairs, c.kind, c.group_of, c.weights)
        est = bootstrap(c.sizes, stat, clusters=c.clusters, n_resamples=params.resamples,
                        confidence=params.confidence, seed=seed, method=method)  # fmt: skip
        out[c.claim] = {"estimate": est.estimate, "p_value": est.p_value(), "ci": list(est.ci),
                        "ci_family": list(est.interval(params.family_level))}  # fmt: skip
        if method != "percentile":
            out[c.claim]["percentile"] = {
                "estimate": est.estimate,
                "p_value": est.percentile_p_value(),
                "ci": list(percentile_interval(est.distribution, params.confidence)),
                "ci_family": list(percentile_interval(est.distribution, params.family_level)),
            }
    return out


def _labels(params: CoverageParams, two_level: bool) -> dict[str, np.ndarray] | None:
    if not two_level:
        return None
    return {m: np.arange(n) % params.clusters for m, n in zip(MAZES, params.sizes, strict=True)}


def _coverage_rows(data: dict[str, Any], i: int, j: int, draws: dict[str, np.ndarray] | None,
                   params: CoverageParams, method: str = "percentile") -> dict[str, list[float]]:  # fmt: skip
    """Data set ``j`` (row ``i`` of ``data``) of a coverage scenario: per claim key
    ``[lo95, hi95, lo_family, hi_family]`` of ``method``; with BCa followed by the same four of the
    percentile intervals of the same resamples."""
    b = {m: data["baseline"][m][i] for m in MAZES}
    t = {m: data["treatment"][m][i] for m in MAZES}
    got = intervals(claims_of("c", b, t, draws, params.family_size), j, params, method)
    out = {}
    for k in CLAIM_KEYS:
        r = got[f"c.{k}"]
        out[k] = [*r["ci"], *r["ci_family"]]
        if "percentile" in r:
            out[k] += [*r["percentile"]["ci"], *r["percentile"]["ci_family"]]
    return out


def _fwer_rows(data: dict[str, Any], i: int, j: int, draws: dict[str, np.ndarray] | None,
               params: CoverageParams, method: str = "percentile") -> dict[str, Any]:  # fmt: skip
    """Data set ``j`` of a swap-null: the family labels (``rules.family_labels``, on the p-values and
    family-level CIs of ``method``) of the twelve claims ``primary.<family>.<method>.<maze|mean>``
    and their 95 % CIs; with BCa also the percentile intervals' labels (``direction_percentile``)."""
    from paper_repro.study.rules import family_labels

    claims = []
    for meth, d in data.items():
        b = {m: d["baseline"][m][i] for m in MAZES}
        t = {m: d["treatment"][m][i] for m in MAZES}
        claims += claims_of(f"primary.{params.fwer_family}.{meth}", b, t, draws, params.family_size)
    got = intervals(claims, j, params, method)
    labels = family_labels({cid: {**r, "informative": True} for cid, r in got.items()}, params.alpha)
    out = {
        "direction": {cid: lab[0] for cid, lab in labels.items()},
        "ci": {cid: r["ci"] for cid, r in got.items()},
    }
    if method != "percentile":
        rows = {cid: {**r["percentile"], "informative": True} for cid, r in got.items()}
        out["direction_percentile"] = {cid: lab[0] for cid, lab in family_labels(rows, params.alpha).items()}
    return out


#: ("coverage" | "fwer", two-level, the scenario's data sets, the interval's method)
Item = tuple[str, bool, dict[str, Any], str]


def _chunk(task: tuple[list[Item], range, CoverageParams]) -> list[list[Any]]:
    """A worker's share: data sets ``js`` of every scenario, per scenario its rows. Data set ``j`` of
    every scenario is bootstrapped under seed ``j``, so the scenarios of one design take the same
    resamples, which the engine then draws once (its cache of recent designs): the one-stage
    scenarios first, then the two-level ones."""
    items, js, params = task
    out: list[list[Any]] = [[] for _ in items]
    order = sorted(range(len(items)), key=lambda k: items[k][1])
    for i, j in enumerate(js):
        for k in order:
            kind, two_level, data, method = items[k]
            rows = _coverage_rows if kind == "coverage" else _fwer_rows
            out[k].append(rows(data, i, j, _labels(params, two_level), params, method))
    return out


def _slice(data: Any, lo: int, hi: int) -> Any:
    if isinstance(data, dict):
        return {k: _slice(v, lo, hi) for k, v in data.items()}
    return data[lo:hi]


def _map(items: list[Item], params: CoverageParams, executor: Any, chunk: int, bar: Any) -> list[list[Any]]:
    """Every scenario's rows, data set by data set, in chunks of ``chunk`` data sets (in the
    executor's processes, or here); in order whatever the executor."""
    spans = [range(lo, min(lo + chunk, params.datasets)) for lo in range(0, params.datasets, chunk)]
    tasks = [([(kind, two, _slice(d, r.start, r.stop), how) for kind, two, d, how in items], r, params)
             for r in spans]  # fmt: skip
    out: list[list[Any]] = [[] for _ in items]
    results = (
        map(_chunk, tasks)
        if executor is None
        else (f.result() for f in [executor.submit(_chunk, t) for t in tasks])
    )
    for r, got in zip(spans, results, strict=True):
        for k, rows in enumerate(got):
            out[k] += rows
        bar.update(len(r) * len(items))
    return out


# ------------------------------------------------------------------------------- the scenarios


def scenarios(params: CoverageParams) -> list[Scenario]:
    """The declared scenarios: per endpoint and beta, complete + P1, draws5 + P2, fixed + P3, and
    draws5 + P1 (for information), in the order their data are spawned (register A76); then P4's,
    complete + P4 per endpoint and beta (register A78), each on its P1 twin's data (``data_of``)."""
    out = []
    for endpoint in params.endpoints:
        for beta in params.betas:
            out += [Scenario(endpoint, beta, "complete", "P1", "P1"), Scenario(endpoint, beta, "draws5", "P2", "P2"),
                    Scenario(endpoint, beta, "fixed", "P3", "P3"), Scenario(endpoint, beta, "draws5", "P1", "info")]  # fmt: skip
    out += [Scenario(e, b, "complete", "P4", "P4") for e in params.endpoints for b in params.betas]
    return out


def fwer_scenarios() -> list[Scenario]:
    """The swap-null's: complete + P1 and draws5 + P2 (beta = 0, register A76), and complete + P4 on
    P1's data (register A78)."""
    return [
        Scenario("swap-null", 0.0, "complete", "P1", "P1"),
        Scenario("swap-null", 0.0, "draws5", "P2", "P2"),
        Scenario("swap-null", 0.0, "complete", "P4", "P4"),
    ]


def _streams(params: CoverageParams, todo: list[Scenario], fw: list[Scenario]) -> dict[str, np.random.SeedSequence]:
    """Per scenario name its data stream: ``SeedSequence(seed)`` spawned once per scenario that owns
    its data (A76's sixteen and two, in their order), a P4 scenario taking its P1 twin's."""
    own = [s for s in todo if s.data_of == s]
    own_fw = [s for s in fw if s.data_of == s]
    spawned = np.random.SeedSequence(params.seed).spawn(len(own) + len(own_fw))
    by_name = {s.name: spawned[i] for i, s in enumerate(own)}
    by_name |= {s.name: spawned[len(own) + i] for i, s in enumerate(own_fw)}
    return {s.name: by_name[s.data_of.name] for s in (*todo, *fw)}


def _rate(hits: np.ndarray) -> dict[str, float]:
    c = float(np.mean(hits))
    return {"coverage": c, "mcse": math.sqrt(c * (1.0 - c) / hits.size)}


def _covers(ci: np.ndarray, target: np.ndarray | float) -> np.ndarray:
    return (ci[:, 0] <= target) & (target <= ci[:, 1])


def _summarise(
    rows: list[dict[str, list[float]]], target: dict[str, float], conditional: dict[str, np.ndarray] | None
) -> dict[str, Any]:
    out = {}
    for k in CLAIM_KEYS:
        a = np.array([r[k] for r in rows], dtype=float)
        one = {"theta": target[k], "ci95": _rate(_covers(a[:, :2], target[k])), "family": _rate(_covers(a[:, 2:4], target[k])),
               "mean_width95": float(np.nanmean(a[:, 1] - a[:, 0]))}  # fmt: skip
        if conditional is not None:
            one["conditional"] = {"ci95": _rate(_covers(a[:, :2], conditional[k])),
                                  "family": _rate(_covers(a[:, 2:4], conditional[k]))}  # fmt: skip
        out[k] = one
    return out


def _worst(claims: dict[str, Any], which: str | None = None) -> dict[str, float]:
    pick = (lambda r: r) if which is None else (lambda r: r[which])
    ci = [pick(r)["ci95"]["coverage"] for r in claims.values()]
    fam = [pick(r)["family"] for r in claims.values()]
    low = min(fam, key=lambda f: f["coverage"])
    return {
        "ci95_min": min(ci),
        "ci95_max": max(ci),
        "family_min": low["coverage"],
        "family_min_mcse": low["mcse"],
    }


def judge(worst: dict[str, float], band: Sequence[float], family_level: float) -> list[str]:
    """The declared rules a scenario's worst claims break (empty: it passes): every claim's 95 %
    coverage in ``band``, the lowest family-level coverage >= ``family_level`` - 2 MCSE."""
    lo, hi = band
    bad = []
    if not (lo <= worst["ci95_min"] and worst["ci95_max"] <= hi):
        bad.append(f"95 % coverage {worst['ci95_min']:.3f}-{worst['ci95_max']:.3f} outside [{lo}, {hi}]")
    floor = family_level - 2 * worst["family_min_mcse"]
    if worst["family_min"] < floor:
        bad.append(f"family coverage {worst['family_min']:.4f} < {floor:.4f}")
    return bad


def run_study(
    params: CoverageParams | None = None,
    *,
    root: Path | str | None = None,
    only: Sequence[str] | None = None,
    fwer: bool = True,
    roles: Sequence[str] | None = None,
    workers: int = 1,
    chunk: int = 50,
    progress: bool = True,
) -> dict[str, Any]:
    """The whole declared study: every coverage scenario (``only``: those whose names are listed;
    ``roles``: those of the listed procedures, e.g. ``["P4"]``, swap-nulls included), the swap-null's
    family-wise error (``fwer``), and each procedure's verdict under the declared rules; with
    ``workers`` > 1 the data sets' intervals run in a process pool (``runner.make_executor``). A
    scenario's data do not depend on which others run. Returns the JSON-safe record."""
    from tqdm.auto import tqdm

    from paper_repro.core.paths import REPO_ROOT
    from paper_repro.store.provenance import provenance
    from paper_repro.study.runner import make_executor

    params = params or CoverageParams()
    root = Path(REPO_ROOT if root is None else root)
    t0, load0, prov = time.perf_counter(), os.getloadavg(), provenance()  # the code that runs: at the start
    pops = {e: load_populations(e, root, params.sets) for e in params.endpoints}
    found = {e: tuple(p.baseline.size for p in pops[e].values()) for e in params.endpoints}
    if any(sizes != params.sizes for sizes in found.values()):
        raise ValueError(f"the populations' pair counts {found} are not the declared sizes {params.sizes}")
    todo = scenarios(params)
    fw = fwer_scenarios()
    if roles is not None and set(roles) - set(ROLES):
        raise ValueError(f"unknown procedure(s) {sorted(set(roles) - set(ROLES))} (known: {', '.join(ROLES)})")
    streams = _streams(params, todo, fw)
    chosen = [(s, streams[s.name]) for s in todo
              if (only is None or s.name in only) and (roles is None or s.role in roles)]  # fmt: skip
    chosen_fw = [(s, streams[s.name]) for s in fw if roles is None or s.role in roles] if fwer else []
    estimands = {e: {f"{b:g}": theta(pops[e], b) for b in params.betas} for e in params.endpoints}
    data = [
        simulate(pops[s.endpoint], s.beta, s.design, params, np.random.default_rng(ss)) for s, ss in chosen
    ]
    items: list[Item] = [("coverage", s.two_level, d, s.method) for (s, _), d in zip(chosen, data, strict=True)]
    if chosen_fw:
        null = {meth: swap_null(load_populations(f"{params.fwer_family}.{meth}", root, params.sets))
                for meth in params.fwer_methods}  # fmt: skip
        items += [
            ("fwer", s.two_level, _swap_data(null, params, np.random.default_rng(ss)), s.method)
            for s, ss in chosen_fw
        ]
    executor = make_executor("process", workers, fork=True) if workers > 1 else None
    bar = tqdm(
        total=params.datasets * len(items),
        desc="coverage",
        unit="set",
        disable=not progress,
        dynamic_ncols=True,
    )
    try:
        rows = _map(items, params, executor, chunk, bar)
    finally:
        bar.close()
        if executor is not None:
            executor.shutdown()
    records = []
    for (s, _), d, r in zip(chosen, data, rows[: len(chosen)], strict=True):
        cond = conditional_theta(pops[s.endpoint], s.beta, d["z"]) if s.design == "fixed" else None
        claims = _summarise(r, estimands[s.endpoint][f"{s.beta:g}"], cond)
        rec = {
            "name": s.name,
            **asdict(s),
            "datasets": params.datasets,
            "claims": claims,
            "worst": _worst(claims),
        }
        rec["failed"] = judge(rec["worst"], params.band, params.family_level)
        if s.method != "percentile":  # A78's check: P1's percentile intervals on the same resamples
            rec["data_of"] = s.data_of.name
            rec["percentile_check"] = _worst(_summarise([{k: v[4:] for k, v in row.items()} for row in r],
                                                        estimands[s.endpoint][f"{s.beta:g}"], None))  # fmt: skip
        if cond is not None:
            rec["worst_conditional"] = _worst(claims, "conditional")
            rec["failed_conditional"] = judge(rec["worst_conditional"], params.band, params.family_level)
        records.append(rec)
    fwer_records = [
        _fwer_record(s, r, params) for (s, _), r in zip(chosen_fw, rows[len(chosen) :], strict=True)
    ]
    return {
        "what": "the measured coverage of the package's own intervals: a plasmode simulation (register A76)",
        "register": "A76" if roles is None else ", ".join(sorted({{"P4": "A78"}.get(r, "A76") for r in roles})),
        "roles": list(ROLES if roles is None else roles),
        "params": {**asdict(params), "family_level": params.family_level},
        "estimands": estimands,
        "scenarios": records,
        "fwer": fwer_records,
        "procedures": procedures(records, fwer_records, params),
        "runtime_s": time.perf_counter() - t0,
        "workers": workers,
        "load_average": {"start": list(load0), "end": list(os.getloadavg())},
        "provenance": prov,
    }


def _fwer_rate(rows: list[dict[str, Any]], key: str = "direction") -> tuple[float, float]:
    """The share of data sets with a label other than ``undetermined``, and its MCSE."""
    rate = float(np.mean([any(v != "undetermined" for v in r[key].values()) for r in rows]))
    return rate, math.sqrt(rate * (1 - rate) / len(rows))


def _fwer_record(s: Scenario, rows: list[dict[str, Any]], params: CoverageParams) -> dict[str, Any]:
    ids = list(rows[0]["direction"])
    per_claim = {cid: float(np.mean([r["direction"][cid] != "undetermined" for r in rows])) for cid in ids}
    covers = {cid: float(np.mean([r["ci"][cid][0] <= 0.0 <= r["ci"][cid][1] for r in rows])) for cid in ids}
    rate, mcse = _fwer_rate(rows)
    limit = params.alpha + 2 * mcse
    out = {"name": f"swap-null {s.design}+{s.procedure}", **asdict(s), "datasets": len(rows), "family": params.fwer_family,
           "fwer": rate, "mcse": mcse, "failed": [f"FWER {rate:.3f} > {limit:.3f}"] if rate > limit else [],
           "rejections": per_claim, "ci95_covers_zero": covers}  # fmt: skip
    if "direction_percentile" in rows[0]:  # A78's check: P1's labels from the same resamples
        check, check_mcse = _fwer_rate(rows, "direction_percentile")
        out["data_of"] = f"swap-null {s.data_of.design}+{s.data_of.procedure}"
        out["percentile_check"] = {"fwer": check, "mcse": check_mcse}
    return out


def procedures(
    records: list[dict[str, Any]], fwer_records: list[dict[str, Any]], params: CoverageParams
) -> dict[str, Any]:
    """Each procedure's verdict under the declared rules: every scenario's every claim's 95 %
    coverage in the band, family-level coverage >= ``1 - alpha / 12 - 2 MCSE`` and the swap-null's
    FWER <= ``alpha + 2 MCSE`` (P3 has no swap-null; it is judged against the unconditional and the
    conditional estimand separately). A procedure without all its scenarios in the record is not judged."""
    out: dict[str, Any] = {}
    judged = (
        ("P1", "P1", None),
        ("P2", "P2", None),
        ("P3 unconditional", "P3", None),
        ("P3 conditional", "P3", "conditional"),
        ("P4", "P4", None),
    )
    for name, role, which in judged:
        mine = [r for r in records if r["role"] == role]
        if not mine and not any(r["role"] == role for r in fwer_records):
            continue  # a record of other procedures only (A76's first run has no P4)
        key = "failed" if which is None else "failed_conditional"
        fails = [f"{r['name']}: {x}" for r in mine for x in r[key]]
        f = [r for r in fwer_records if r["role"] == role]
        fails += [f"{r['name']}: {x}" for r in f for x in r["failed"]]
        complete = len(mine) == len(params.endpoints) * len(params.betas) and (role == "P3" or len(f) == 1)
        out[name] = {"scenarios": [r["name"] for r in mine], "fwer": [r["name"] for r in f], "complete": complete,
                     "passes": (not fails) if complete else None, "failed": fails}  # fmt: skip
    return out


def _params_of(record: dict[str, Any]) -> CoverageParams:
    """The :class:`CoverageParams` a record was run with."""
    got = {k: v for k, v in record["params"].items() if k != "family_level"}
    return CoverageParams(**{k: tuple(v) if isinstance(v, list) else v for k, v in got.items()})


def _check(new: dict[str, Any], base: list[dict[str, Any]], key: str) -> bool | None:
    """Whether a BCa record's percentile check equals its P1 twin's committed record (None: no twin)."""
    twin = next((r for r in base if r["name"] == new.get("data_of")), None)
    if twin is None or "percentile_check" not in new:
        return None
    if key == "worst":
        return bool(new["percentile_check"] == twin["worst"])
    return bool(new["percentile_check"]["fwer"] == twin["fwer"])


def merge_records(base: dict[str, Any], new: dict[str, Any]) -> dict[str, Any]:
    """A committed record with a later run's scenarios added (register A78: P4 beside A76's first
    run). The declared parameters must be the same; a scenario of the same name is replaced, every
    other record kept as it ran; the verdicts are recomputed over all; the base's runtime, load and
    provenance stay at the top and each later run's are listed in ``later_runs``; a P4 record's
    percentile check is compared with its P1 twin (``percentile_check_matches``)."""
    if json.loads(json.dumps(base["params"])) != json.loads(json.dumps(new["params"])):
        raise ValueError("the records' declared parameters differ: they are not runs of one study")
    names = {r["name"] for r in new["scenarios"]} | {r["name"] for r in new["fwer"]}
    scen = [r for r in base["scenarios"] if r["name"] not in names]
    fw = [r for r in base["fwer"] if r["name"] not in names]
    added_scen = [{**r, "percentile_check_matches": _check(r, scen, "worst")} if "percentile_check" in r else r
                  for r in new["scenarios"]]  # fmt: skip
    added_fw = [{**r, "percentile_check_matches": _check(r, fw, "fwer")} if "percentile_check" in r else r
                for r in new["fwer"]]  # fmt: skip
    later = [r for r in base.get("later_runs", []) if not set(r["scenarios"] + r["fwer"]) <= names]
    later.append({
        "register": new.get("register"), "roles": new.get("roles"),
        "scenarios": [r["name"] for r in new["scenarios"]], "fwer": [r["name"] for r in new["fwer"]],
        "runtime_s": new["runtime_s"], "workers": new["workers"], "load_average": new["load_average"],
        "provenance": new["provenance"],
    })  # fmt: skip
    out = {**base, "scenarios": scen + added_scen, "fwer": fw + added_fw, "later_runs": later}
    out["procedures"] = procedures(out["scenarios"], out["fwer"], _params_of(base))
    return out
