"""``pool``: the pooled claims of two disjoint seed sets analysed together, and the replication
check of one set against the other (register A58, A64, A65, A68).

Both sets' summaries carry, in every per-maze pooled claim (``claims.POOLED_CLAIMS``: the primary
endpoints, the yoked control, the why), the per-seed values of both arms and the calibration draw
each seed took its T from (``details.values``); nothing else is read, so pooling needs no stored run.
The pooled claim resamples within each (maze, set) stratum, two-level: first the calibration draws
(each with the seeds it serves), then the seeds within each drawn draw, so the pooled CI includes the
calibration's variance (the T of each set's draws; A65). Every label is repeated under the bootstrap
seeds of ``claims.MONTE_CARLO_SEEDS`` (A64). Per claim, the replication check asks whether the two
sets' 95 % CIs overlap, whether the CI of B - A contains 0, and whether a label flips
(:func:`paper_repro.study.verdicts.flip`): *hard* (definite in both sets and different), *soft*
(definite in one set only, with the seeds per maze that would make the pooled CI settle it).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from paper_repro.core.jsonsafe import json_safe
from paper_repro.stats.paired import seeds_needed
from paper_repro.store.provenance import provenance, registry_hash
from paper_repro.study.claims import (
    AFFORDABLE_SEEDS_PER_MAZE,
    BORDERLINE,
    CLAIMS,
    MONTE_CARLO_SEEDS,
    POOLED_CLAIMS,
    Measurement,
)
from paper_repro.study.endpoints import (
    ENDPOINT_FUNCTIONS,
    PairedClaim,
    estimate_claims,
    paired_claim,
    sensitivity_statistics,
)
from paper_repro.study.rules import decide, decide_families
from paper_repro.study.scales import MAZE_IDS
from paper_repro.study.verdicts import flip, replication

__all__ = ["cmd_pool", "pool"]

SETS = ("A", "B")
Key = tuple[str, str]
_SOLVED = ("baseline_solved", "treatment_solved")


def _kind(cid: str) -> str:
    family = CLAIMS[cid].family
    return ENDPOINT_FUNCTIONS[family][1] if family in ENDPOINT_FUNCTIONS else "relative"


def _family_size(cid: str) -> int:
    family = CLAIMS[cid].family
    return sum(1 for x in CLAIMS.values() if x.family == family) if family else 1


def _per_maze(cid: str, summary: dict[str, Any]) -> list[tuple[str, str]]:
    """(maze id, the per-maze claim holding its values) of a pooled claim: itself, or for a
    ``.mean`` the per-maze claims of its prefix."""
    prefix, mz = cid.rsplit(".", 1)
    if mz != "mean":
        return [(mz if mz in MAZE_IDS.values() else "", cid)]
    return [(m, f"{prefix}.{m}") for m in MAZE_IDS.values() if f"{prefix}.{m}" in summary["claims"]]


def _claims(cid: str, summaries: dict[str, dict[str, Any]]) -> tuple[PairedClaim, PairedClaim]:
    """The pooled claim (strata (maze, set), a group per maze) and its B - A difference (each
    stratum its own group, weighted -1 / +1 per set over the mazes), from both sets' per-seed values."""
    a = summaries["A"]
    parts = _per_maze(cid, a)
    strata: dict[Key, Any] = {}
    draws: dict[Key, Any] | None = {}
    solved: dict[Key, Any] = {}
    horizon: dict[Key, float] = {}
    for mz, source in parts:
        for s in SETS:
            d = summaries[s]["claims"][source]["details"]
            v = d["values"]
            strata[(mz, s)] = (v["baseline"], v["treatment"])
            if draws is not None and "draws" in v:
                draws[(mz, s)] = v["draws"]
            else:
                draws = None
            if all(k in v for k in _SOLVED) and "horizon" in d:
                solved[(mz, s)] = [np.asarray(v[k], dtype=bool) for k in _SOLVED]
                horizon[(mz, s)] = float(d["horizon"])
    kind, size = _kind(cid), _family_size(cid)
    group = {k: k[0] for k in strata}
    pooled, kept = paired_claim(cid, strata, draws=draws, kind=kind, group_of=group, family_size=size)
    if len(solved) == len(strata):
        cols = {k: (*pooled.pairs[k], solved[k][0][kept[k]], solved[k][1][kept[k]]) for k in strata}
        pooled = PairedClaim(**{**pooled.__dict__, "extra": sensitivity_statistics(cols, horizon, group)})
    per_set = {k: (-1.0 if k[1] == "A" else 1.0) / len(parts) for k in strata}
    diff, _ = paired_claim(f"{cid} (B - A)", strata, draws=draws, kind=kind, group_of={k: k for k in strata},
                           weights=per_set, family_size=size)  # fmt: skip
    return pooled, diff


def _labels(cid: str, row: dict[str, Any]) -> list[str | None]:
    if CLAIMS[cid].family is None:
        return [row["verdict"]]
    return [row["direction"], row["size"], row["equivalence"]]


def _n_to_settle(est: float, ci: list[float], edges: list[float], n: int) -> int | None:
    """Pairs the pooled CI would need (its half-width shrinking as 1 / sqrt(n)) to clear the
    nearest label edge (0 for a direction; the paper's band for a size): a rough planning number."""
    lo, hi = ci
    if not all(math.isfinite(x) for x in (est, lo, hi)) or not edges:
        return None
    gap = min(abs(est - e) for e in edges)
    return None if gap == 0 else max(n, int(seeds_needed(n, (hi - lo) / 2, gap)))


def _to_settle(m: Measurement, label: str, edges: list[float]) -> int | None:
    """0 for a definite label; else the pairs per maze :func:`_n_to_settle` gives (None: no n)."""
    return 0 if label not in ("undetermined", BORDERLINE) else _n_to_settle(m.ours, m.details["ci_family"], edges, m.n or 0)


def power(measurements: list[Measurement]) -> dict[str, Any]:
    """Per per-maze primary claim of the pooled sets: its labels, and for each label the seeds per
    maze (pairs, both sets together) its family-level CI would need to settle it (0: settled; None:
    no n, the estimate sits on the edge): the direction clearing 0, the size (where the paper gives a
    number) clearing the nearest edge of the paper's band; and whether that is affordable
    (``claims.AFFORDABLE_SEEDS_PER_MAZE``)."""
    rows: dict[str, Any] = {}
    for m in measurements:
        c = CLAIMS[m.claim]
        if m.claim.endswith(".mean") or m.direction is None:
            continue
        need = {"direction": _to_settle(m, m.direction, [0.0])}
        if m.size is not None and isinstance(c.paper, float) and c.tolerance:
            need["size"] = _to_settle(m, m.size, [c.paper - c.tolerance, c.paper + c.tolerance])
        rows[m.claim] = {
            "n": m.n, "direction": m.direction, "size": m.size, "seeds_to_settle": need,
            "affordable": {k: v is not None and v <= AFFORDABLE_SEEDS_PER_MAZE for k, v in need.items()},
        }  # fmt: skip
    return {"affordable_seeds_per_maze": AFFORDABLE_SEEDS_PER_MAZE, "claims": rows}


def pool(a: dict[str, Any], b: dict[str, Any], *, n_resamples: int = 19_999) -> dict[str, Any]:
    """The pooled summary of seed sets ``a`` and ``b`` (two ``reproduce`` summaries of one registry)."""
    summaries = {"A": a, "B": b}
    if a.get("claims_registry") != b.get("claims_registry"):
        raise ValueError(
            f"the two summaries were made under different claims registries ({a.get('claims_registry')}, "
            f"{b.get('claims_registry')}): pool two sets analysed under one registry"
        )
    overlap = set(a["seeds"]) & set(b["seeds"])
    if overlap or set(a["calibration_seeds"]) & set(b["calibration_seeds"]):
        raise ValueError("the two seed sets (or their calibration seeds) overlap: a replication needs disjoint sets")
    cids = [cid for cid in POOLED_CLAIMS if cid in a["claims"] and cid in b["claims"]]
    planned = {cid: _claims(cid, summaries) for cid in cids}
    est = estimate_claims([c for pair in planned.values() for c in pair], seeds=MONTE_CARLO_SEEDS,
                          n_resamples=n_resamples)  # fmt: skip
    measurements, checks = [], {}
    for cid in cids:
        e, diff = est[cid], est[f"{cid} (B - A)"]
        lo, hi = e["ci"]
        m = Measurement(cid, e["estimate"], lo, hi, e["n"], details={**e, "sets": list(SETS)})
        measurements.append(m)
        ra, rb = a["claims"][cid], b["claims"][cid]
        rep = replication((ra["ci_low"], ra["ci_high"]), ra["ours"], (rb["ci_low"], rb["ci_high"]), rb["ours"],
                          tuple(diff["ci"]))  # fmt: skip
        la, lb = _labels(cid, ra), _labels(cid, rb)
        names = ("verdict",) if CLAIMS[cid].family is None else ("direction", "size", "equivalence")
        flips = {n: flip(x, y) if x is not None and y is not None else "none" for n, x, y in zip(names, la, lb, strict=True)}
        checks[cid] = {
            **rep,
            "difference_b_minus_a": {"estimate": diff["estimate"], "ci": diff["ci"]},
            "labels": {"A": la, "B": lb},
            "flip": flips,
        }
    _informative(measurements, summaries)
    decide_families(measurements)
    for m in measurements:
        if CLAIMS[m.claim].family is None:
            decide(m)
    for m in measurements:
        c, chk = CLAIMS[m.claim], checks[m.claim]
        if any(f == "soft" for f in chk["flip"].values()) and c.family is not None:
            band = [c.paper - c.tolerance, c.paper + c.tolerance] if isinstance(c.paper, float) and c.tolerance else []
            edges = [0.0, *band] if chk["flip"].get("size") == "soft" else [0.0]
            chk["pairs_to_settle"] = _n_to_settle(m.ours, m.details["ci_family"], edges, m.n or 0)
    hard = sorted(cid for cid, chk in checks.items() if "hard" in chk["flip"].values())
    soft = sorted(cid for cid, chk in checks.items() if "soft" in chk["flip"].values())
    return json_safe({
        "scale": "pooled",
        "sets": {k: {key: s.get(key) for key in ("scale", "seeds", "calibration_seeds", "code_version",
                                                  "claims_registry", "thresholds", "calibration")}
                 for k, s in summaries.items()},
        # the sets' registry; the pooled labels are decided by the current one (``registry_now``), which
        # may have grown by other studies' declarations since (REPRODUCE.md's changes after measuring)
        "claims_registry": a.get("claims_registry"),
        "registry_now": registry_hash(),
        "calibration_seeds": {k: s["calibration_seeds"] for k, s in summaries.items()},
        "n_resamples": n_resamples,
        "provenance": provenance(),
        "claims": {m.claim: m.to_dict() for m in measurements},
        "replication": {"claims": checks, "hard_flips": hard, "soft_flips": soft},
        "power": power(measurements),
    })  # fmt: skip


def _informative(measurements: list[Measurement], summaries: dict[str, dict[str, Any]]) -> None:
    """A pooled no-loss claim is informative where every maze's traditional arm succeeds often enough
    over both sets' seeds together (A67); its success rates are those of the pooled seeds."""
    from paper_repro.study.claims import INFORMATIVE_SUCCESS, NO_LOSS_FAMILIES

    for m in measurements:
        if CLAIMS[m.claim].family not in NO_LOSS_FAMILIES:
            continue
        rates = {}
        for mz, source in _per_maze(m.claim, summaries["A"]):
            both = [summaries[s]["claims"][source]["details"]["values"] for s in SETS]
            pairs = [(np.asarray(v["baseline"], dtype=float), np.asarray(v["treatment"], dtype=float)) for v in both]
            ok = [~(np.isnan(x) | np.isnan(y)) for x, y in pairs]
            base = np.concatenate([x[k] for (x, _), k in zip(pairs, ok, strict=True)])
            treat = np.concatenate([y[k] for (_, y), k in zip(pairs, ok, strict=True)])
            rates[mz] = {"baseline": float(base.mean()) if base.size else None,
                         "treatment": float(treat.mean()) if treat.size else None}  # fmt: skip
        m.details["success_rates"] = rates if m.claim.endswith(".mean") else next(iter(rates.values()))
        m.details["informative"] = all(r["baseline"] is not None and r["baseline"] >= INFORMATIVE_SUCCESS
                                       for r in rates.values())  # fmt: skip


def cmd_pool(args: Any) -> int:
    out = pool(json.loads(Path(args.a).read_text()), json.loads(Path(args.b).read_text()))
    from paper_repro.store.cache import write_atomic

    write_atomic(Path(args.out), json.dumps(out, indent=1, allow_nan=False))
    rep = out["replication"]
    print(f"pooled {len(out['claims'])} primary claims -> {args.out}; hard flips {len(rep['hard_flips'])}, "
          f"soft flips {len(rep['soft_flips'])}")  # fmt: skip
    for cid in rep["hard_flips"]:
        print(f"hard flip: {cid} {rep['claims'][cid]['labels']}")
    return 0
