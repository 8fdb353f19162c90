"""The pooled labels under the rules that A64, A65 and A67 replaced, recomputed from the committed
per-seed values (REPRODUCE.md's changes after measuring): each of those rules was chosen after
results on the same seeds had been seen, so the answer is shown under the rule before and after.

* A64 before: one bootstrap seed at 9,999 resamples (after: 20 seeds at 19,999, ``borderline`` where
  they differ);
* A65 before: T held fixed (the seeds' calibration draws not resampled; after: the two-level bootstrap);
* A67 before: no ``not informative`` (a no-loss label read wherever the traditional arm succeeds at all).

``python -m paper_repro.study.disclosure`` writes ``expectations/superseded/rules_before_after.json``.
"""

from __future__ import annotations

import contextlib
import json
import sys
from collections.abc import Iterator
from typing import Any

from paper_repro.core.paths import EXPECTATIONS

__all__ = ["labels_under_old_rules"]

OUT = EXPECTATIONS / "superseded" / "rules_before_after.json"


@contextlib.contextmanager
def _patched(module: Any, **values: Any) -> Iterator[None]:
    old = {k: getattr(module, k) for k in values}
    try:
        for k, v in values.items():
            setattr(module, k, v)
        yield
    finally:
        for k, v in old.items():
            setattr(module, k, v)


def _labels(pooled: dict[str, Any]) -> dict[str, list[Any]]:
    return {cid: [m.get("direction"), m.get("size"), m.get("equivalence"), m.get("verdict")]
            for cid, m in pooled["claims"].items()}  # fmt: skip


def labels_under_old_rules(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    """The pooled labels of sets ``a`` and ``b`` under the current rules and under each old one."""
    from paper_repro.study import pooling

    def strip_draws(s: dict[str, Any]) -> dict[str, Any]:
        s = json.loads(json.dumps(s))
        for m in s["claims"].values():
            (m.get("details") or {}).get("values", {}).pop("draws", None)
        return s

    now = pooling.pool(a, b)
    with _patched(pooling, MONTE_CARLO_SEEDS=(0,)):
        a64 = pooling.pool(a, b, n_resamples=9_999)
    a65 = pooling.pool(strip_draws(a), strip_draws(b))
    import paper_repro.study.claims as claims

    with _patched(claims, INFORMATIVE_SUCCESS=0.0):
        a67 = pooling.pool(a, b)
    return {
        "sets": {"A": a.get("claims_registry"), "B": b.get("claims_registry")},
        "now": _labels(now), "A64_before": _labels(a64), "A65_before": _labels(a65), "A67_before": _labels(a67),
    }  # fmt: skip


if __name__ == "__main__":
    a, b = (json.loads((EXPECTATIONS / f"{n}.json").read_text()) for n in ("powered", "powered_b"))
    OUT.write_text(json.dumps(labels_under_old_rules(a, b), indent=1) + "\n")
    print(f"wrote {OUT}")
    sys.exit(0)
