"""The package's layers, read from the imports written in the sources (``ast``, a function's lazy
import too): no module imports from a layer above its own, no import cycle, at most 12 modules at
the top level, at least 3 subpackages, no two modules with one file name."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "paper_repro"

#: Bottom to top: a module imports from its own layer or the layers below. The tools (argument types,
#: the plot style) serve the study and the entry points; the experiments' registry
#: (``experiments/__init__.py``, names and ``load_experiment``) is read by the commands, the experiment modules sit
#: on top with the command line.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("core", ("paper_repro.core",)),
    ("store", ("paper_repro.store",)),
    ("env", ("paper_repro.env",)),
    ("agent", ("paper_repro.agent",)),
    ("integrations", ("paper_repro.integrations",)),
    ("stats", ("paper_repro.stats",)),
    ("tools", ("paper_repro.argtypes", "paper_repro.plotting")),
    ("study", ("paper_repro.study",)),
    ("report", ("paper_repro.report",)),
    ("app", ("paper_repro", "paper_repro.__main__", "paper_repro.cli", "paper_repro.scripts", "paper_repro.bench",
             "paper_repro.cost_calibration", "paper_repro.reproduce", "paper_repro.experiments")),
)
MAX_TOP_LEVEL = 12


def layer_of(module: str) -> int:
    """The index in :data:`LAYERS` of ``module``: its subpackage's layer, or its own entry."""
    if module.startswith("paper_repro.experiments."):
        return len(LAYERS) - 1  # an experiment module: on top
    for i, (_, names) in enumerate(LAYERS):
        for name in names:
            if module == name or (name != "paper_repro" and module.startswith(name + ".")):
                return i
    raise KeyError(f"{module}: in no layer (add it to tests/test_layers.py's LAYERS)")


def module_name(path: Path) -> str:
    if path.is_relative_to(PACKAGE):
        parts = ["paper_repro", *path.relative_to(PACKAGE).with_suffix("").parts]
    else:
        parts = ["paper_repro", "experiments", *path.relative_to(ROOT / "experiments").with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    files = [*PACKAGE.rglob("*.py"), *(ROOT / "experiments").glob("*.py")]
    return {module_name(p): p for p in files if "__pycache__" not in p.parts}


def imports(path: Path, known: set[str]) -> set[str]:
    """The package's modules ``path`` imports (``from P import n``: the module ``P.n`` if there is
    one, else ``P``)."""
    here = module_name(path).split(".")
    package = here if path.name == "__init__.py" else here[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "paper_repro"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = ".".join(package[: len(package) - node.level + 1] + ([node.module] if node.module else []))
            elif node.module and node.module.split(".")[0] == "paper_repro":
                base = node.module
            else:
                continue
            found |= {f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names}
    return found


def graph() -> dict[str, set[str]]:
    mods = modules()
    known = set(mods)
    return {name: imports(path, known) & known - {name} for name, path in mods.items()}


def test_every_import_goes_down_or_sideways() -> None:
    upward = [
        f"{m} ({LAYERS[layer_of(m)][0]}) imports {d} ({LAYERS[layer_of(d)][0]})"
        for m, deps in sorted(graph().items())
        for d in sorted(deps)
        if layer_of(d) > layer_of(m)
    ]
    assert upward == []


def cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(g[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle() -> None:
    assert cycles(graph()) == []


def test_the_checks_see_an_upward_import_and_a_cycle() -> None:
    g = {"paper_repro.core.config": {"paper_repro.study.claims"}, "paper_repro.study.claims": {"paper_repro.core.config"}}
    assert cycles(g) == [sorted(g)]
    assert layer_of("paper_repro.study.claims") > layer_of("paper_repro.core.config")
    assert layer_of("paper_repro.experiments.fig6_lazy") >= layer_of("paper_repro.experiments")
    # the experiments' registry sits with them on the top floor: study/ cannot import it
    assert layer_of("paper_repro.experiments") > layer_of("paper_repro.study.plan")
    with pytest.raises(KeyError, match="in no layer"):
        layer_of("paper_repro.new_top_level_module")
    found = graph()
    assert "paper_repro.core.config" in found["paper_repro.agent.trainer"]  # the reader reads imports
    assert "paper_repro.agent.gym_trainer" in found["paper_repro.agent.trainer"]  # a lazy one too


def test_few_top_level_modules_and_named_subpackages() -> None:
    top = sorted(p.stem for p in PACKAGE.glob("*.py") if p.name != "__init__.py")
    subpackages = sorted(p.parent.name for p in PACKAGE.glob("*/__init__.py"))
    assert len(top) <= MAX_TOP_LEVEL, top
    assert len(subpackages) >= 3
    assert {f"paper_repro.{s}" for s in subpackages} <= {n for _, names in LAYERS for n in names}


def test_module_file_names_are_unique() -> None:
    """The code version counts a module by its file name, whatever its subpackage
    (``provenance.code_version``): so no two modules of the package share one."""
    names = [p.name for p in PACKAGE.rglob("*.py") if p.name != "__init__.py" and "__pycache__" not in p.parts]
    assert len(names) == len(set(names))


def test_readme_layout_table_is_true() -> None:
    """README's layout table names every module of the package, each in its layer, and nothing
    that does not exist."""
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    section = text.split("\n## Layout\n", 1)[1].split("\n## ", 1)[0]
    named: dict[str, str] = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 3 or not cells[0].startswith("`"):
            continue
        base = ""
        for token in re.findall(r"`([\w./]+)`", cells[0]):
            if "/" in token.rstrip("/"):
                base = token.rsplit("/", 1)[0] + "/"
            path = ROOT / (token if "/" in token.rstrip("/") or token.endswith("/") else base + token)
            assert path.exists(), f"README names {token}, which does not exist"
            if path.suffix == ".py" and path.is_relative_to(PACKAGE):
                named[module_name(path)] = cells[2]
    package = {m for m, p in modules().items() if p.is_relative_to(PACKAGE) and p.name != "__init__.py"}
    assert package - set(named) == set(), "modules the README's layout table does not name"
    wrong = {m: layer for m, layer in named.items() if LAYERS[layer_of(m)][0] != layer}
    assert wrong == {}


def test_readme_names_the_modules_a_run_is_keyed_on() -> None:
    """README's list of the modules the code version hashes is compute_modules(), no more, no less."""
    import re

    from paper_repro.store.provenance import compute_modules

    text = (ROOT / "README.md").read_text()
    listed = re.search(r"compute_modules\(\)`:\n?([a-z_, \n]+)\)", text)
    assert listed is not None
    names = {n.strip() for n in listed.group(1).replace("\n", " ").split(",")}
    assert names == {Path(m).stem for m in compute_modules()}
