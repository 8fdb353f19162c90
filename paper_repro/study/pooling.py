"""``pool``: the primary claims of two disjoint seed sets analysed together, and the replication
check of one set against the other (register A58).

Both sets' summaries carry, in every per-maze primary claim, the per-seed values of both arms
(``details.values``); nothing else is read, so pooling needs no stored run. The pooled claim
resamples seed pairs within each (maze, set) stratum, so each set keeps its own calibration (its
own T and N) and the pooled CI includes the calibration's variance. Per claim, the replication
check asks whether the two sets' 95 % CIs overlap, whether the CI of B - A contains 0, and whether
a label flips: *hard* (definite in both sets and different), *soft* (definite in one set only,
with the seeds per maze that would make the pooled CI settle it).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from paper_repro.core.jsonsafe import json_safe
from paper_repro.stats.paired import seeds_needed
from paper_repro.store.provenance import provenance, registry_hash
from paper_repro.study.claims import AFFORDABLE_SEEDS_PER_MAZE, CLAIMS, Measurement
from paper_repro.study.endpoints import ENDPOINT_FUNCTIONS, paired_bootstrap
from paper_repro.study.rules import decide_families
from paper_repro.study.scales import MAZE_IDS
from paper_repro.study.verdicts import replication

__all__ = ["cmd_pool", "pool"]

_MAZE_OF_ID = {v: k for k, v in MAZE_IDS.items()}
SETS = ("A", "B")


def _values(summary: dict[str, Any], cid: str) -> tuple[list[float], list[float]]:
    v = summary["claims"][cid]["details"]["values"]
    return v["baseline"], v["treatment"]


def _strata(summaries: dict[str, dict[str, Any]], prefix: str, mazes: list[str]) -> dict[tuple[str, str], Any]:
    return {(mz, s): _values(summaries[s], f"{prefix}.{mz}") for mz in mazes for s in SETS}


def _flip(a: str, b: str) -> str:
    """:func:`paper_repro.study.verdicts.flip` for any label vocabulary (the no-loss labels too): ``hard``
    if both are definite (not ``undetermined``) and differ, ``soft`` if exactly one is definite."""
    if a == b:
        return "none"
    definite = (a != "undetermined") + (b != "undetermined")
    return "hard" if definite == 2 else "soft"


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
    return 0 if label != "undetermined" else _n_to_settle(m.ours, m.details["ci_family"], edges, m.n or 0)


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


def pool(a: dict[str, Any], b: dict[str, Any], *, n_resamples: int = 9999) -> dict[str, Any]:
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
    measurements, checks = [], {}
    for cid, c in CLAIMS.items():
        if not c.primary or cid not in a["claims"] or cid not in b["claims"]:
            continue
        assert c.family is not None
        prefix, mz = cid.rsplit(".", 1)
        mazes = [m for m in MAZE_IDS.values() if f"{prefix}.{m}" in a["claims"]] if mz == "mean" else [mz]
        kind = ENDPOINT_FUNCTIONS[c.family][1]
        size = sum(1 for x in CLAIMS.values() if x.family == c.family)
        strata = _strata(summaries, prefix, mazes)
        est = paired_bootstrap(strata, kind=kind, group_of={k: k[0] for k in strata}, family_size=size,
                               n_resamples=n_resamples, seed=0)  # fmt: skip
        per_set = {k: (-1.0 if k[1] == "A" else 1.0) / len(mazes) for k in strata}
        diff = paired_bootstrap(strata, kind=kind, group_of={k: k for k in strata}, weights=per_set,
                                family_size=size, n_resamples=n_resamples, seed=0)  # fmt: skip
        lo, hi = est["ci"]
        measurements.append(Measurement(cid, est["estimate"], lo, hi, est["n"], details={**est, "sets": list(SETS)}))
        ra, rb = a["claims"][cid], b["claims"][cid]
        la = [ra["direction"], ra["size"], ra["equivalence"]]
        lb = [rb["direction"], rb["size"], rb["equivalence"]]
        rep = replication((ra["ci_low"], ra["ci_high"]), ra["ours"], (rb["ci_low"], rb["ci_high"]), rb["ours"],
                          tuple(diff["ci"]))  # fmt: skip
        flips = {
            name: _flip(x, y) if x is not None and y is not None else "none"
            for name, x, y in zip(("direction", "size", "equivalence"), la, lb, strict=True)
        }
        checks[cid] = {
            **rep,
            "difference_b_minus_a": {"estimate": diff["estimate"], "ci": diff["ci"]},
            "labels": {"A": la, "B": lb},
            "flip": flips,
        }
    decide_families(measurements)
    for m in measurements:
        c, chk = CLAIMS[m.claim], checks[m.claim]
        if any(f == "soft" for f in chk["flip"].values()):
            band = [c.paper - c.tolerance, c.paper + c.tolerance] if isinstance(c.paper, float) and c.tolerance else []
            edges = [0.0, *band] if chk["flip"]["size"] == "soft" else [0.0]
            chk["pairs_to_settle"] = _n_to_settle(m.ours, m.details["ci_family"], edges, m.n or 0)
    hard = sorted(cid for cid, chk in checks.items() if "hard" in chk["flip"].values())
    soft = sorted(cid for cid, chk in checks.items() if "soft" in chk["flip"].values())
    return json_safe({
        "scale": "pooled",
        "sets": {k: {key: s.get(key) for key in ("scale", "seeds", "calibration_seeds", "code_version",
                                                  "claims_registry", "thresholds")} for k, s in summaries.items()},
        # the sets' registry; the pooled labels are decided by the current one (``registry_now``), which
        # may have grown by other studies' declarations since (REPRODUCE.md's changes after measuring)
        "claims_registry": a.get("claims_registry"),
        "registry_now": registry_hash(),
        "calibration_seeds": {k: s["calibration_seeds"] for k, s in summaries.items()},
        "provenance": provenance(),
        "claims": {m.claim: m.to_dict() for m in measurements},
        "replication": {"claims": checks, "hard_flips": hard, "soft_flips": soft},
        "power": power(measurements),
    })  # fmt: skip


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
