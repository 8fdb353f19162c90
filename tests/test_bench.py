"""Tests for paper_repro.bench: it runs end to end and validates its arguments (no speed asserted)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from paper_repro import bench


def test_bench_runs_and_ends_with_the_speedup_line(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("stable_baselines3")
    # the cold compile (a fresh process with an empty numba cache; its time is in the bench): not here
    monkeypatch.setattr(bench, "compile_seconds", lambda: {"cold": 1.0, "cached": 0.5})
    assert bench.main(["--reps", "1", "--steps", "500"]) == 0
    out = capsys.readouterr().out
    lines = out.strip().splitlines()
    assert re.fullmatch(r"speedup_vs_sb3: [0-9.]+", lines[-1])
    table = next(line for line in lines if line.startswith("env-steps/s"))
    assert len(re.findall(r"[0-9,]+ \(", table)) == 3  # compiled, numpy and SB3 side by side
    for unit in ("update", "greedy_action", "env_step", "episode_end_check_10x10"):
        assert re.search(rf"us_per_{unit}: [0-9.]+", out), unit
    assert "compile time" in out and "peak RSS" in out


@pytest.mark.parametrize(
    "argv",
    [["--reps", "0"], ["--reps", "x"], ["--steps", "-5"], ["--steps", "10"], ["--seed", "-1"], ["--bogus"],
     ["--calibrate"]],
)  # fmt: skip
def test_bad_arguments_exit_2_with_one_line(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        bench.main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "error" in err


def test_full_repro_estimate_is_steps_over_rate() -> None:
    assert bench.estimate_full_repro_hours(1000.0, total_env_steps=3_600_000) == pytest.approx(1.0)
    assert bench.estimate_full_repro_hours(2000.0) == pytest.approx(bench.FULL_REPRO_ENV_STEPS / 2000 / 3600)
    with pytest.raises(ValueError):
        bench.estimate_full_repro_hours(0.0)


def test_halves_of_a_flat_and_of_a_slowing_run() -> None:
    # 1 ms per step throughout: both halves 1000 µs/step
    h1, h2 = bench.halves({"env_steps": 1000, "wall_time_s": 1.0}, {"env_steps": 2000, "wall_time_s": 2.0})
    assert h1 == pytest.approx(1000.0) and h2 == pytest.approx(1000.0)
    # the second 1000 steps take 3 s: 3000 µs/step there
    assert bench.halves({"env_steps": 1000, "wall_time_s": 1.0}, {"env_steps": 2000, "wall_time_s": 4.0})[1] == pytest.approx(3000.0)
    with pytest.raises(ValueError):
        bench.halves({"env_steps": 1000, "wall_time_s": 1.0}, {"env_steps": 1000, "wall_time_s": 1.0})


@pytest.mark.parametrize("n", [0, 1, 31, 32, 37, 2048])
def test_the_floor_probe_computes_y_times_a_plus_b(n: int) -> None:
    """The probe's kernel (explicit vectors of numerics.ROW_LANES, four at a time, then one by one)
    does y = y * a + b on every element, unfused, as numpy does, and nothing else."""
    y = np.linspace(-1.0, 1.0, n)
    expected = y.copy()
    for _ in range(3):
        expected = expected * 0.5 + 0.25
    bench._probe(y, 0.5, 0.25, 3)
    assert np.array_equal(y.view(np.int64), expected.view(np.int64))
