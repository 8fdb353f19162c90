"""docs/tutorial.py is a jupytext percent script whose cells parse, and CI runs it: ``nox -s tutorial``
exists and ``.ci/run`` calls it. The tutorial itself is not run here (it trains and compiles; CI runs
it through nox)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TUTORIAL = ROOT / "docs" / "tutorial.py"


def _cells(text: str) -> list[tuple[str, str]]:
    """(kind, source) of every ``# %%`` cell: ``markdown`` for ``# %% [markdown]``, else ``code``;
    the jupytext header before the first marker is left out."""
    cells: list[tuple[str, str]] = []
    kind, lines = None, []
    for line in text.splitlines():
        if line.startswith("# %%"):
            if kind is not None:
                cells.append((kind, "\n".join(lines)))
            kind, lines = ("markdown" if "[markdown]" in line else "code"), []
        elif kind is not None:
            lines.append(line)
    if kind is not None:
        cells.append((kind, "\n".join(lines)))
    return cells


def test_cells_of_a_percent_script() -> None:
    cells = _cells("# header\n# %% [markdown]\n# text\n\n# %%\nx = 1\n# %%\ny = x\n")
    assert cells == [("markdown", "# text\n"), ("code", "x = 1"), ("code", "y = x")]


def test_tutorial_cells_parse() -> None:
    text = TUTORIAL.read_text(encoding="utf-8")
    ast.parse(text, filename=str(TUTORIAL))  # as `python docs/tutorial.py` runs it
    cells = _cells(text)
    kinds = [k for k, _ in cells]
    assert kinds[0] == "markdown" and "code" in kinds and kinds.count("markdown") >= 4
    for i, (kind, source) in enumerate(cells):
        if kind == "code":
            ast.parse(source, filename=f"{TUTORIAL.name} cell {i}")
        else:  # text cells are comments only, so the script runs as plain Python
            body = [line for line in source.splitlines() if line.strip()]
            assert body and all(line.startswith("#") for line in body), (
                f"cell {i} has a line that is not a comment"
            )


def test_tutorial_uses_the_package_api_and_checks_the_committed_number() -> None:
    text = TUTORIAL.read_text(encoding="utf-8")
    for name in ('gym.make("paper_repro/Maze-10x10-v0")', "make_config(", "train(", "read_table(", "TableSource(",
                 "paired_estimate(", "greedy_trace(", "expectations", "assert "):  # fmt: skip
        assert name in text, f"docs/tutorial.py does not use {name}"


def _sessions(tree: ast.Module) -> dict[str, ast.FunctionDef]:
    out = {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            for dec in node.decorator_list:
                if ast.unparse(dec.func if isinstance(dec, ast.Call) else dec) == "nox.session":
                    out[node.name] = node
    return out


def test_nox_has_the_tutorial_session() -> None:
    sessions = _sessions(ast.parse((ROOT / "noxfile.py").read_text()))
    assert "tutorial" in sessions
    body = ast.unparse(sessions["tutorial"])
    assert "_install(session)" in body  # the locked environment, like verify_data
    assert "'python', 'docs/tutorial.py'" in body


def test_ci_runs_the_tutorial_after_verify_data() -> None:
    lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    at = lines.index("nox -s tutorial")
    assert lines.index("nox -s verify_data") < at
    assert lines[at + 1] == "drop tutorial"


def test_readme_links_the_tutorial_from_use() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    use = readme.split("\n## Use\n", 1)[1].split("\n## ", 1)[0]
    assert len(re.findall(r"\(docs/tutorial\.py\)", use)) == 1
