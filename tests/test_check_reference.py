"""``reproduce`` writes under the results directory only, never the committed files ``check``
compares it with; ``check`` picks the committed reference of the summary's scale by default."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

from paper_repro.cli import build_parser, main
from paper_repro.core.paths import FIGURES, REPO_ROOT
from paper_repro.study import check, scales
from paper_repro.study.context import build_context, committed_summary, is_full
from paper_repro.study.scales import SCALES, Protocol

#: What a reproduction is checked against, and the documents generated from it.
COMMITTED = ("expectations", "figures", "docs", "data", "REPRODUCE.md", "README.md")


def checkout_digest() -> dict[str, str]:
    """sha256 of every file of :data:`COMMITTED`, by path relative to the checkout."""
    out = {}
    for name in COMMITTED:
        top = REPO_ROOT / name
        for path in sorted([top] if top.is_file() else top.rglob("*")):
            if path.is_file():
                out[path.relative_to(REPO_ROOT).as_posix()] = hashlib.sha256(path.read_bytes()).hexdigest()
    return out


def tiny_full() -> Protocol:
    """A protocol named "full" that ``committed_summary`` and ``is_full`` take for the committed
    one once it replaces ``SCALES["full"]``: one seed, one maze, a tiny budget."""
    return Protocol(
        "full", (0,), ("10x10",), (1,), (("max_env_steps", 2000), ("min_episodes", 10)), n_resamples=99, reps=50
    )


def test_a_full_scale_reproduce_leaves_the_checkout_byte_for_byte_unchanged(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(scales.SCALES, "full", tiny_full())
    assert committed_summary(SCALES["full"]) == "full.json" and is_full(SCALES["full"])  # what it used to rewrite
    before = checkout_digest()
    results = tmp_path / "results"
    rc = main(["reproduce", "--results-dir", str(results), "--workers", "1", "--no-progress"])
    assert rc == 0
    assert checkout_digest() == before
    summary = json.loads((results / "summary.json").read_text())
    assert summary["scale"] == "full" and summary["seeds"] == [0]
    assert (results / "verdicts.md").is_file()
    assert (results / "figures" / "fig6_lazy.png").stat().st_size > 1000
    capsys.readouterr()
    # check's default reference is the committed full.json, another protocol: one line, exit 2
    assert main(["check", "--summary", str(results / "summary.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "seeds differ from the committed full.json" in err[0]
    # against a committed reference of that protocol (here: itself) every claim passes
    monkeypatch.setattr(check, "EXPECTATIONS", tmp_path)
    (tmp_path / "full.json").write_text((results / "summary.json").read_text())
    assert main(["check", "--summary", str(results / "summary.json")]) == 0
    out = capsys.readouterr().out.splitlines()
    assert "against" in out[0] and out[0].endswith("full.json (timing: counts)")
    assert out[1].split() == ["claim", "committed", "reproduced", "tolerance", "within"]
    assert out[-1] == f"{len(summary['claims'])} passed, 0 failed"
    assert checkout_digest() == before


def test_only_update_expectations_puts_the_figures_in_the_committed_folder(tmp_path: Path) -> None:
    results = tmp_path / "results"
    for argv, figures in (([], results / "figures"), (["--update-expectations"], FIGURES)):
        args = build_parser().parse_args(["reproduce", "--results-dir", str(results), *argv])
        assert build_context(args).figures_dir == figures
    args = build_parser().parse_args(["figures", "--scale", "quick", "--results-dir", str(results), "--update-expectations"])
    assert build_context(args, offline=True).figures_dir == results / "figures"  # figures/ is the full run's
    with pytest.raises(SystemExit):  # the one flag replaces --no-update-docs
        build_parser().parse_args(["reproduce", "--no-update-docs"])


def _summary(scale: str, ours: float, **extra: object) -> dict:
    claim = {"ours": ours, "verdict": "reproduced", "details": {}}
    return {"scale": scale, "claims": {"fig6.lazy.10.modelled": claim}, **extra}


def test_check_defaults_to_the_committed_summary_of_the_scale(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    assert check.committed_reference({"scale": "quick"}) == REPO_ROOT / "expectations" / "quick.json"
    monkeypatch.setattr(check, "EXPECTATIONS", tmp_path)
    (tmp_path / "quick.json").write_text(json.dumps(_summary("quick", -0.45, seeds=[0, 1, 2])))
    s = tmp_path / "s.json"
    s.write_text(json.dumps(_summary("quick", -0.50, seeds=[0, 1, 2])))
    assert main(["check", "--summary", str(s)]) == 0  # within 0.10
    out = capsys.readouterr().out.splitlines()
    assert out[2].split() == ["PASS", "fig6.lazy.10.modelled", "-0.45", "-0.5", "±0.1", "yes"]
    s.write_text(json.dumps(_summary("quick", -0.70, seeds=[0, 1, 2])))
    assert main(["check", "--summary", str(s)]) == 1  # a breach
    out = capsys.readouterr().out.splitlines()
    assert out[2].split()[0] == "FAIL" and out[2].split()[-1] == "no"
    assert out[3].startswith("FAIL  fig6.lazy.10.modelled: ours -0.7 is not within tolerance 0.1")
    for summary, message in (
        (_summary("tiny", -0.5), "no committed reference for scale 'tiny'"),
        (_summary("powered", -0.5), "no committed reference"),  # not in tmp_path
        (_summary("quick", -0.5, seeds=[5]), "seeds differ from the committed quick.json"),
    ):
        s.write_text(json.dumps(summary))
        assert main(["check", "--summary", str(s)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], err


def test_check_rows_keep_check_summary_and_time_claims_are_noted_by_default() -> None:
    from paper_repro.study.claims import CLAIMS

    cid = next(c for c, claim in CLAIMS.items() if claim.timing and claim.rule == "effect")
    details = {"baseline": {"success_rate": 1.0}, "treatment": {"success_rate": 1.0}}
    exp = {"claims": {cid: {"ours": -0.5, "verdict": "reproduced", "details": details}}}
    got = {"claims": {cid: {"ours": 0.9, "verdict": "not reproduced", "details": details}}}
    strict = check.compare(got, exp)
    assert check.check_summary(got, exp) == [(c.claim, c.passed, c.reason) for c in strict]
    assert not strict[0].passed and strict[0].within is False
    counts = check.compare(got, exp, timing="counts")
    assert counts[0].passed and counts[0].noted and "note" in counts[0].reason
    assert any("no (noted)" in line for line in check.check_table(counts))


def test_the_default_check_imports_no_learner(tmp_path: Path) -> None:
    summary = tmp_path / "s.json"
    summary.write_text(json.dumps({"scale": "quick", "claims": {}}))
    code = (
        "import sys; from paper_repro.cli import main; "
        f"rc = main(['check', '--summary', {str(summary)!r}]); "
        "heavy = [m for m in ('torch', 'gymnasium', 'numba', 'paper_repro.agent.trainer') if m in sys.modules]; "
        "print(rc, heavy)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO_ROOT, check=True)
    assert out.stdout.strip().splitlines()[-1] == "1 []"  # every claim of quick.json missing: exit 1
