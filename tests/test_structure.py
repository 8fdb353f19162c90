"""The restructuring issue's defects and structure rules, each with a test that failed before the fix:
the claims registry decides, offline figures write nothing, one statistic for the reported
``.mean`` number, ``is None`` counts, one unit per console line, lazy imports, docs that match."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as st

import paper_repro.experiments as experiments
from paper_repro.core.config import make_config
from paper_repro.report.tables import print_measurements
from paper_repro.stats.paired import compare_ratio_of_means, min_detectable_effect
from paper_repro.store.result import RunResult
from paper_repro.study.claims import Measurement
from paper_repro.study.measures import counts_summary, until_solved

ROOT = Path(__file__).resolve().parents[1]


def test_mean_claims_test_and_mde_are_those_of_the_reported_statistic() -> None:
    """Defect 4: p and MDE of a mean-over-mazes claim belong to the mean of the per-maze changes,
    not to seconds averaged over mazes (which the slow maze dominates)."""
    rng = np.random.default_rng(1)
    slow_b = 1000 + rng.normal(0, 50, 10)
    slow_t = slow_b + rng.normal(0, 50, 10)  # no effect, large noise in seconds
    fast_b = 1 + rng.uniform(0, 0.1, 10)
    fast_t = 0.5 * fast_b  # a clean -50 % on the small maze
    c = compare_ratio_of_means([(slow_b, slow_t), (fast_b, fast_t)], n_resamples=99, seed=0)
    w = ((slow_t - slow_b) / slow_b.mean() + (fast_t - fast_b) / fast_b.mean()) / 2
    assert c.rel_change == pytest.approx(np.mean(w))  # the statistic is the mean of w
    assert c.p_value == pytest.approx(st.wilcoxon(w).pvalue)
    assert c.mde_rel == pytest.approx(min_detectable_effect(float(np.std(w, ddof=1)), 10))
    seconds = (slow_t - slow_b + fast_t - fast_b) / 2  # the old, wrong basis
    assert c.p_value != pytest.approx(st.wilcoxon(seconds).pvalue)
    # one task: unchanged (the per-seed differences in units of the baseline mean)
    one = compare_ratio_of_means([(fast_b, fast_t)], n_resamples=99, seed=0)
    d = fast_t - fast_b
    assert one.p_value == pytest.approx(st.wilcoxon(d).pvalue)
    assert one.mde_rel == pytest.approx(min_detectable_effect(float(np.std(d, ddof=1)), 10) / fast_b.mean())


def _run(**counters: object) -> RunResult:
    base = {"solved": True, "solved_updates": 0, "updates": 500, "solved_step": 40, "env_steps": 900}
    base.update({"solved_time_s": 0.1, "wall_time_s": 2.0})
    base.update(counters)
    return RunResult(make_config("5x5:2"), 0, base)


def test_a_run_solved_with_zero_updates_counts_zero() -> None:
    """Defect 6: ``solved_updates or updates`` reported 500 for a run solved with 0 updates."""
    r = _run()
    assert until_solved(r, "updates") == 0
    assert until_solved(r, "env_steps") == 40
    assert counts_summary([r])["median_updates"] == 0
    unsolved = _run(solved=False, solved_updates=None, solved_step=None, solved_time_s=None)
    assert until_solved(unsolved, "updates") == 500 and until_solved(unsolved, "time_s") == 2.0


def test_no_experiment_or_library_code_uses_or_for_counts() -> None:
    for path in [*ROOT.glob("experiments/*.py"), *ROOT.glob("paper_repro/**/*.py")]:
        text = path.read_text()
        assert '["solved_updates"] or' not in text and '["solved_step"] or' not in text, path.name


def test_console_line_shows_paper_and_ours_in_one_unit() -> None:
    """Defect 8: ``paper -47.79 %  ours -0.5083`` mixed a percentage and a fraction."""
    out = io.StringIO()
    m = Measurement("fig6.lazy.10", -0.5083, -0.6, -0.4, 10, verdict="reproduced")
    print_measurements([m, Measurement("table2.random.10", 784.0, verdict="not reproduced")], out)
    first, second = (" ".join(line.split()) for line in out.getvalue().splitlines())
    assert "paper -47.79 % ours -50.83 % [-60.0 %, -40.0 %]" in first
    assert "paper 13258 ours 784" in second


def test_reproduce_md_and_fig6_describe_the_statistic_that_is_used() -> None:
    """Defect 5: the docs described the per-seed relative change; the code uses the change of
    the mean time."""
    text = (ROOT / "REPRODUCE.md").read_text()
    measured = text.split("## What is measured", 1)[1].split("\n## ", 1)[0]
    assert "change of the mean" in measured
    assert "the per-seed relative change, its mean" not in measured
    doc = (ROOT / "experiments" / "fig6_lazy.py").read_text().split('"""')[1]
    assert "relative change of the mean" in doc and "Ours: per-seed relative change" not in doc


def test_offline_figures_on_an_archive_without_runs_write_nothing(capsys: pytest.CaptureFixture[str]) -> None:
    """Defect 3: ``figures --results-dir /proc`` tried to write failures/*.txt there."""
    from paper_repro.cli import main

    rc = main(["figures", "--scale", "quick", "--mazes", "10x10", "--seeds", "0-0", "--results-dir", "/proc"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "not stored in /proc" in err[0]


def test_check_and_help_do_not_import_torch_or_gymnasium(tmp_path: Path) -> None:
    summary = tmp_path / "s.json"
    summary.write_text(json.dumps({"claims": {}}))
    code = (
        "import sys; from paper_repro.cli import main; "
        f"main(['check', '--summary', {str(summary)!r}, '--expected', {str(summary)!r}]); "
        "heavy = [m for m in ('torch', 'gymnasium', 'numba', 'paper_repro.agent.trainer') if m in sys.modules]; "
        "print(heavy)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"
    out = subprocess.run(
        [
            sys.executable,
            "-c",
            "import paper_repro, sys; print('torch' in sys.modules, paper_repro.make_config)",
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=True,
    )
    assert out.stdout.startswith("False")


def test_experiment_modules_only_declare_measure_and_draw() -> None:
    """No experiment sets a verdict or builds its own command line: the registry decides and
    ``paper_repro.scripts.cli_main`` parses."""
    for path in sorted((ROOT / "experiments").glob("*.py")):
        text = path.read_text()
        assert "verdict=" not in text and ".verdict =" not in text, path.name
        if path.stem in experiments.CHECKS:  # checks with their own command line, no sweep options
            continue
        assert "OneLineParser(" not in text and "argparse.ArgumentParser(" not in text, path.name


def test_every_experiment_follows_the_one_protocol_and_no_helper_is_defined_twice() -> None:
    """Every experiment module (the checks of ``experiments.CHECKS`` aside) is ``measure`` / ``draw`` (and
    ``report``) through the one command path, none has a ``run`` of its own, and a name a module
    defines beside those hooks is defined in no other module: shared code lives in the package."""
    import ast

    hooks = {"measure", "report", "draw", "add_arguments"}
    seen: dict[str, str] = {}
    for path in sorted((ROOT / "experiments").glob("*.py")):
        if path.stem == "__init__" or path.stem in experiments.CHECKS:
            continue
        names = {n.name for n in ast.parse(path.read_text()).body if isinstance(n, ast.FunctionDef)}
        assert {"measure", "draw"} <= names and "run" not in names, path.name
        for name in names - hooks:
            assert name not in seen, f"{name} is defined in {seen.get(name)} and {path.name}"
            seen[name] = path.name


def test_the_bootstrap_lives_in_one_module_and_statistics_import_no_learner() -> None:
    """Every function named for the bootstrap is defined in ``stats/resampling.py`` (the one
    engine every interval is drawn by); no ``stats/`` module imports the learner and no ``agent/``
    module imports the study."""
    import ast

    for path in sorted((ROOT / "paper_repro").rglob("*.py")):
        tree = ast.parse(path.read_text())
        rel = path.relative_to(ROOT / "paper_repro").as_posix()
        defs = [n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef) and "bootstrap" in n.name]
        assert not defs or rel == "stats/resampling.py", (rel, defs)
        imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
        imported |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        if rel.startswith("stats/"):
            assert not any(m.startswith("paper_repro.agent") for m in imported), rel
        if rel.startswith("agent/"):
            assert not any(m.startswith("paper_repro.study") for m in imported), rel


def test_numba_cache_is_keyed_by_the_kernels_sources() -> None:
    """A kernel cached by numba embeds the kernels it calls from other files, and numba re-checks
    only its own file: so the cache directory changes with any source a kernel can read (the
    learner, the config, the env, a module defining a cached kernel), unless the user chose one
    (NUMBA_CACHE_DIR)."""
    import hashlib
    import os

    import paper_repro

    here = Path(paper_repro.__file__).resolve().parent
    sources = paper_repro._kernel_sources(here)
    assert here / "agent" / "qnet.py" in sources and here / "bench.py" in sources  # a cached kernel's module
    assert here / "report" / "blocks.py" not in sources  # an edit there keeps the compiled cache
    h = hashlib.sha256()
    for f in sources:
        h.update(f.relative_to(here).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    probe = (
        "import paper_repro, os, numba; print(os.environ['NUMBA_CACHE_DIR']); print(numba.config.CACHE_DIR)"
    )
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, check=True)
    expected = str(here / "__pycache__" / f"numba-{h.hexdigest()[:16]}")
    assert out.stdout.split() == [expected, expected]
    env["NUMBA_CACHE_DIR"] = "/tmp/users-own-choice"
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["/tmp/users-own-choice"] * 2


def test_nothing_is_loaded_by_path_and_the_experiment_registry_is_complete() -> None:
    """Experiments import each other and are imported by name (``paper_repro.experiments``); no
    module of the package, its experiments or its tests loads a file by path or edits sys.path."""
    from paper_repro.experiments import load_experiment

    files = sorted(p.stem for p in (ROOT / "experiments").glob("*.py") if p.stem != "__init__")
    assert sorted(experiments.MODULES) == files and len(set(experiments.MODULES)) == len(files)
    assert Path(load_experiment("power").__file__).resolve() == ROOT / "experiments" / "power.py"
    with pytest.raises(ValueError, match="unknown experiment"):
        load_experiment("no_such_experiment")
    forbidden = ("spec_from_file_location", "sys.path.insert", "sys.path.append", "sys.path[")
    offenders = [
        f"{p.relative_to(ROOT)}: {bad}"
        for folder in ("paper_repro", "experiments", "tests")
        for p in (ROOT / folder).rglob("*.py")
        for bad in forbidden
        if bad in p.read_text() and p.name != "test_structure.py"
    ]
    assert offenders == []


#: The modules (or the class's module) of the names README's run path uses.
_RUN_PATH_MODULES = {
    "cli": "paper_repro.cli",
    "reproduce": "paper_repro.reproduce",
    "Context": "paper_repro.study.context",
    "runner": "paper_repro.study.runner",
    "trainer": "paper_repro.agent.trainer",
}


def test_the_run_path_readme_names_is_real() -> None:
    """README's Layout names the path from ``nox -s reproduce`` to the step loop as one chain of
    functions: each function there, and each calling the next (``cli.main`` runs the command's
    function its parser names, as for every command; ``run_sweep`` trains with ``trainer.train``,
    its default run function, through the pool or in-process)."""
    import ast
    import importlib
    import inspect
    import re
    import textwrap

    from paper_repro.agent.trainer import train
    from paper_repro.study.runner import run_sweep

    readme = (ROOT / "docs" / "architecture.md").read_text()
    [chain] = re.findall(r"`(cli\.main(?: → [\w.]+)+)`", readme)
    assert "A run goes `nox -s reproduce`" in readme and '"paper_repro", "reproduce"' in (ROOT / "noxfile.py").read_text()
    names = chain.split(" → ")
    assert names[0] == "cli.main" and names[-1] == "trainer.run_episode"  # the loop over steps
    from paper_repro.cli import build_parser

    parsed = build_parser().parse_args(["reproduce"])
    # the command's handler imports its module when it runs and calls the chain's next function
    handler = parsed.func
    assert handler.__module__ == "paper_repro.cli" and f"import {names[1].split('.')[1]}" in inspect.getsource(handler)
    funcs = []
    for name in names:
        head, attr = name.split(".")
        module = importlib.import_module(_RUN_PATH_MODULES[head])
        func = getattr(getattr(module, head) if head[0].isupper() else module, attr)
        funcs.append(inspect.unwrap(getattr(func, "py_func", func)))  # a numba kernel's Python source
    assert inspect.signature(run_sweep).parameters["run_fn"].default is train
    for caller, name, callee in zip(funcs, names, names[1:], strict=False):
        if name in ("runner.run_sweep", "cli.main"):
            continue  # checked above: the run function it submits, the command's function
        tree = ast.parse(textwrap.dedent(inspect.getsource(caller)))
        called = {
            n.func.attr if isinstance(n.func, ast.Attribute) else getattr(n.func, "id", None)
            for n in ast.walk(tree)
            if isinstance(n, ast.Call)
        }
        assert callee.split(".")[-1] in called, f"{name} does not call {callee}"
