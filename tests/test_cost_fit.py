"""The cost model's fit (experiments/cost_model.py) against hand-computed values."""

from __future__ import annotations

import pytest

from paper_repro.experiments import load_experiment


def test_fit_reports_the_least_squares_line() -> None:
    fit = load_experiment("cost_model").fit
    # measured = 0.5 x modelled + 0.1 exactly: slope 0.5, intercept 0.1
    rows = [{"measured_s": 0.5 * m + 0.1, "modelled_s": m} for m in (1.0, 2.0, 4.0)]
    f = fit(rows)
    assert f["slope"] == pytest.approx(0.5) and f["intercept_s"] == pytest.approx(0.1)
    # R² of measured against modelled with no fitting: 1 - SSE / SST by hand
    y, m = [0.6, 1.1, 2.1], [1.0, 2.0, 4.0]
    sse = sum((a - b) ** 2 for a, b in zip(y, m, strict=True))
    mean = sum(y) / 3
    sst = sum((a - mean) ** 2 for a in y)
    assert f["r2"] == pytest.approx(1 - sse / sst)
    assert f["n_runs"] == 3 and f["total_modelled_s"] == pytest.approx(7.0)
