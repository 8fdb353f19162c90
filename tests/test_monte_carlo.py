"""The committed labels do not depend on the bootstrap's seed (register A64).

Every pooled label was decided under the 20 bootstrap seeds of ``claims.MONTE_CARLO_SEEDS`` and is
definite only when all gave it. Here the labelling of the committed data is rerun under bootstrap
seeds that decided nothing, from the two powered sets' committed per-seed values: every definite
label must come out the same."""

from __future__ import annotations

import json

import pytest

from paper_repro.core.paths import EXPECTATIONS
from paper_repro.study.claims import BORDERLINE, CLAIMS, MONTE_CARLO_SEEDS
from paper_repro.study.endpoints import estimate_claims
from paper_repro.study.pooling import _claims
from paper_repro.study.rules import family_labels

#: Seeds outside MONTE_CARLO_SEEDS; the families the audit found nearest an edge.
OTHER_SEEDS = (1000, 1001)
FAMILIES = ("compute.rho32", "updates")


def _load(name: str) -> dict:
    return json.loads((EXPECTATIONS / name).read_text())


def test_every_pooled_label_records_its_monte_carlo_agreement() -> None:
    pooled = _load("powered_pooled.json")
    for cid, m in pooled["claims"].items():
        if CLAIMS[cid].family is None and CLAIMS[cid].rule != "yoked":
            continue
        mc = m["details"]["monte_carlo"]
        assert mc["bootstrap_seeds"] == len(MONTE_CARLO_SEEDS) >= 20, cid
        labels = [m.get("direction"), m.get("size"), m.get("equivalence"), m.get("verdict")]
        if BORDERLINE not in labels:
            assert mc["agreement"] == 1.0, cid  # no definite label with a dissenting seed


@pytest.mark.parametrize("family", FAMILIES)
def test_definite_labels_survive_other_bootstrap_seeds(family: str) -> None:
    pooled = _load("powered_pooled.json")
    sets = {"A": _load("powered.json"), "B": _load("powered_b.json")}
    cids = [cid for cid in pooled["claims"] if CLAIMS[cid].family == family]
    assert len(cids) == 12
    planned = [_claims(cid, sets)[0] for cid in cids]
    est = estimate_claims(planned, seeds=OTHER_SEEDS, n_resamples=pooled["n_resamples"])
    for i, _ in enumerate(OTHER_SEEDS):
        rows = {
            cid: {
                "estimate": est[cid]["estimate"],
                "p_value": est[cid]["monte_carlo"]["p_value"][i],
                "ci_family": est[cid]["monte_carlo"]["ci_family"][i],
                "informative": pooled["claims"][cid]["details"].get("informative", True),
            }
            for cid in cids
        }
        for cid, (direction, size, equivalence, _) in family_labels(rows).items():
            committed = pooled["claims"][cid]
            for got, label in ((direction, committed["direction"]), (size, committed["size"]),
                               (equivalence, committed["equivalence"])):  # fmt: skip
                if label != BORDERLINE:
                    assert got == label, (cid, label, got)
