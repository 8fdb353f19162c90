"""The figure block: a committed figure and the line naming the script, summary and revision its
PNG records."""

from __future__ import annotations

from pathlib import Path

from paper_repro.report.format import UnknownBlock


# -- figures --------------------------------------------------------------------------------------
def block_figure(root: Path, stem: str | None) -> str:
    """A figure and its caption line, naming the script, summary and revision its PNG records."""
    from paper_repro.plotting import FIGURE_SOURCES, read_source

    if not stem:
        raise UnknownBlock("the figure block needs a figure name: <!-- BEGIN GENERATED figure NAME -->")
    png = root / "figures" / f"{stem}.png"
    if not png.is_file():
        return f"*`figures/{stem}.png` is not committed yet.*"
    got = read_source(png)
    script, summary = FIGURE_SOURCES.get(stem, ("unknown", "unknown"))
    if got:
        caption = (
            f"`figures/{stem}.png`: drawn by `{got.get('Experiment', script)}` from `{got.get('Summary', summary)}` "
            f"at git `{got.get('GitRevision', '?')[:7]}`."
        )
    else:
        caption = (
            f"`figures/{stem}.png`: drawn by `{script}` from `{summary}` (this file predates the source "
            "metadata; the next run that draws it records script, summary and revision in it)."
        )
    return f"![{stem}](figures/{stem}.png)\n\n{caption}"
