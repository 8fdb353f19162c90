"""Every figure names its source: the experiment script, the summary and the git revision, in the
PNG's text chunks and the PDF's info dictionary (paper_repro.plotting.save, the one place figures
are saved)."""

from __future__ import annotations

from pathlib import Path

from paper_repro import plotting
from paper_repro.core.paths import EXPERIMENTS, FIGURES, REPO_ROOT
from paper_repro.store.provenance import git_revision


def test_a_tiny_draw_of_fig6_records_its_source(tmp_path: Path) -> None:
    fig, axes = plotting.figure()
    axes[0, 0].plot([0, 1], [1, 0])
    paths = plotting.save(fig, tmp_path / "fig6_lazy")
    assert [p.name for p in paths] == ["fig6_lazy.png", "fig6_lazy.pdf"]
    for path in paths:
        source = plotting.read_source(path)
        assert set(source) == set(plotting.SOURCE_KEYS), path
        assert source["Experiment"] == "experiments/fig6_lazy.py"
        assert (REPO_ROOT / source["Experiment"]).is_file()
        assert source["GitRevision"] == (git_revision() or "unknown")


def test_outside_figures_the_summary_is_the_calling_contexts(tmp_path: Path) -> None:
    class FakeContext:  # what plotting looks for up the stack: results_dir and figures_dir
        results_dir = tmp_path / "results"
        figures_dir = tmp_path / "results" / "figures"

        def savefig(self, fig, name):
            return plotting.save(fig, self.figures_dir / name)

    fig, _ = plotting.figure()
    png = FakeContext().savefig(fig, "fig7_norep")[0]
    source = plotting.read_source(png)
    assert source["Summary"] == (tmp_path / "results" / "summary.json").resolve().as_posix()
    assert source["Experiment"] == "experiments/fig7_norep.py"


def test_every_committed_figure_has_a_known_script_and_summary() -> None:
    stems = {p.stem for p in FIGURES.glob("*.png")} | {p.stem for p in FIGURES.glob("*.pdf")}
    assert stems, "no committed figures"
    for stem in sorted(stems):
        assert stem in plotting.FIGURE_SOURCES, f"figures/{stem}: add it to plotting.FIGURE_SOURCES"
        script, summary = plotting.FIGURE_SOURCES[stem]
        assert (REPO_ROOT / script).is_file(), script
        assert Path(script).parent == Path(EXPERIMENTS.name)
        for name in summary.split(", "):
            assert (REPO_ROOT / name).is_file(), name


def test_records_name_their_figures_relative_to_the_checkout(tmp_path: Path) -> None:
    from paper_repro.core.paths import REPO_ROOT, repo_relative

    assert repo_relative(REPO_ROOT / "figures" / "beyond_sb3_curves.png") == "figures/beyond_sb3_curves.png"
    assert repo_relative(tmp_path / "a.png") == str(tmp_path / "a.png")  # outside the checkout: unchanged
