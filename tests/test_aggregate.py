"""Tests for paper_repro.stats.aggregate (rliable) on tiny hand-computed matrices.

Skipped without rliable (the ``stats`` extra), except the check that its absence is reported.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys

import numpy as np
import pytest

from paper_repro.stats.aggregate import iqm, normalise, probability_of_improvement

needs_rliable = pytest.mark.skipif(
    importlib.util.find_spec("rliable") is None, reason="rliable not installed (extra 'stats')"
)
R = 50  # bootstrap replications in tests (speed)


def test_missing_rliable_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "rliable", None)  # import rliable -> ImportError
    with pytest.raises(ImportError, match=r"paper_repro\[stats\]"):
        iqm({"a": [[1.0]]})
    with pytest.raises(ImportError, match=r"paper_repro\[stats\]"):
        probability_of_improvement([[1.0]], [[2.0]])


def test_normalise_by_hand() -> None:
    out = normalise({"trad": [[10, 20], [30, 40]], "lazy": [[5, 10], [15, 20]]}, "trad")
    np.testing.assert_allclose(out["trad"], [[0.5, 2 / 3], [1.5, 4 / 3]])  # task means 20, 30
    np.testing.assert_allclose(out["lazy"], [[0.25, 1 / 3], [0.75, 2 / 3]])
    with pytest.raises(ValueError):
        normalise({"a": [[1.0]]}, "b")
    with pytest.raises(ValueError, match="tasks"):
        normalise({"a": [[1.0, 2.0]], "b": [[1.0]]}, "a")


@needs_rliable
def test_poi_all_below_is_zero_and_faster_is_one() -> None:
    x, y = [[1, 2], [3, 4]], [[5, 6], [7, 8]]
    r = probability_of_improvement(x, y, reps=R)
    assert (r.point, r.ci_low, r.ci_high) == (0.0, 0.0, 0.0)
    fast = probability_of_improvement(x, y, lower_is_better=True, reps=R)
    assert (fast.point, fast.ci_low, fast.ci_high) == (1.0, 1.0, 1.0)
    assert (fast.runs, fast.tasks, fast.metric) == ((2, 2), 2, "probability_of_improvement")


@needs_rliable
def test_poi_hand_values_ties_and_task_average() -> None:
    # One task: x = (1, 2) against y = (2, 2): pairs <, <, =, = -> (0 + 0 + 1/2 + 1/2) / 4.
    assert probability_of_improvement([1, 2], [2, 2], reps=R).point == pytest.approx(0.25)
    # Two tasks: x wins every pair on task 0, loses every pair on task 1 -> mean 1/2.
    r = probability_of_improvement([[9, 0], [8, 1]], [[1, 8], [2, 9]], reps=R)
    assert r.point == pytest.approx(0.5) and r.ci_low <= r.point <= r.ci_high
    # Unequal run counts: x = (1, 3, 5) against y = (2, 4): x wins (3,2), (5,2), (5,4) = 3/6.
    assert probability_of_improvement([1, 3, 5], [2, 4], reps=R).point == pytest.approx(0.5)
    # Times: P(x faster than y) = P(y over x).
    a, b = [[3.0, 5.0], [1.0, 7.0], [4.0, 4.0]], [[2.0, 6.0], [5.0, 8.0], [6.0, 3.0]]
    assert probability_of_improvement(a, b, lower_is_better=True, reps=R).point == pytest.approx(
        probability_of_improvement(b, a, reps=R).point
    )


@needs_rliable
def test_iqm_by_hand() -> None:
    out = iqm({"a": [[1, 2], [3, 100]], "b": np.arange(8.0).reshape(4, 2)}, reps=R)
    assert out["a"].point == pytest.approx(2.5)  # 4 scores, one trimmed each end: mean(2, 3)
    assert out["b"].point == pytest.approx(3.5)  # 0..7, two trimmed each end: mean(2, 3, 4, 5)
    for e in out.values():
        assert e.ci_low <= e.point <= e.ci_high and e.metric == "iqm"
    norm = iqm({"trad": [[10, 20], [30, 40]], "lazy": [[5, 10], [15, 20]]}, normalise_by="trad", reps=R)
    assert norm["trad"].point == pytest.approx(1.0)  # mean(2/3, 4/3)
    assert norm["lazy"].point == pytest.approx(0.5)


@needs_rliable
def test_nan_runs_dropped() -> None:
    out = iqm({"a": [[1, 2], [np.nan, 50], [3, 100]]}, reps=R)["a"]
    assert out.runs == (2,) and out.point == pytest.approx(2.5)
    r = probability_of_improvement([[1.0], [np.nan]], [[2.0]], reps=R)
    assert r.runs == (1, 1) and r.point == 0.0


@needs_rliable
def test_deterministic_given_seed_and_global_state_restored() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(8, 3))
    y = x + rng.normal(0.3, 1.0, size=(8, 3))
    before = np.random.get_state()[1].copy()
    p1 = probability_of_improvement(x, y, reps=R, seed=1)
    assert p1 == probability_of_improvement(x, y, reps=R, seed=1)
    p2 = probability_of_improvement(x, y, reps=R, seed=2)
    assert p2.point == p1.point and (p2.ci_low, p2.ci_high) != (p1.ci_low, p1.ci_high)
    i1 = iqm({"x": x, "y": y}, reps=R, seed=5)
    # A method's CI does not depend on the other methods in the dict.
    assert iqm({"x": x}, reps=R, seed=5)["x"] == i1["x"]
    assert iqm({"y": y}, reps=R, seed=5)["y"] == i1["y"]
    np.testing.assert_array_equal(np.random.get_state()[1], before)
    d = json.loads(json.dumps(p1.to_dict(), allow_nan=False))
    assert d["runs"] == [8, 8] and d["seed"] == 1


@needs_rliable
@pytest.mark.filterwarnings("ignore:random_state is deprecated:FutureWarning")
def test_rliable_random_state_alone_is_not_reproducible() -> None:
    """Why aggregate seeds numpy's legacy global generator: rliable 1.2.0 ignores random_state."""
    from rliable import library, metrics

    x = np.random.default_rng(0).normal(size=(10, 3))
    saved = np.random.get_state()
    try:
        cis = [
            library.get_interval_estimates(
                {"x": x},
                lambda a: np.array([metrics.aggregate_iqm(a)]),
                reps=R,
                random_state=np.random.RandomState(1),
            )[1]["x"]
            for _ in range(2)
        ]
    finally:
        np.random.set_state(saved)
    assert not np.array_equal(cis[0], cis[1])


def test_module_imports_without_rliable() -> None:
    code = "import sys; import paper_repro.stats.aggregate, paper_repro.stats.survival; print('rliable' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
