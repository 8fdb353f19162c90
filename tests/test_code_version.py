"""The code version follows what a training run computes: the syntax trees of the modules the
training loops import, without docstrings and comments. Each edit is made on a copy of the package."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

import paper_repro
from paper_repro.store import provenance
from paper_repro.store.provenance import code_version, compute_modules

PACKAGE = Path(paper_repro.__file__).resolve().parent


@pytest.fixture
def copy(tmp_path: Path) -> Path:
    """A copy of the package's sources (no caches)."""
    dst = tmp_path / "paper_repro"
    shutil.copytree(PACKAGE, dst, ignore=shutil.ignore_patterns("__pycache__"))
    return dst


def edit(path: Path, old: str, new: str) -> None:
    text = path.read_text(encoding="utf-8")
    assert text.count(old) >= 1, f"{old!r} not in {path.name}"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")


def test_compute_modules_are_the_training_loops_imports() -> None:
    got = compute_modules()
    assert got == (
        "core/config.py",
        "agent/exploration.py",
        "agent/gym_trainer.py",
        "core/jsonsafe.py",
        "env/maze.py",
        "agent/numerics.py",
        "agent/qnet.py",
        "agent/qnet_dispatch.py",
        "agent/replay.py",
        "store/result.py",
        "agent/schedules.py",
        "agent/trainer.py",
        "agent/warm.py",
        "core/zoo.py",
    )
    # the analysis, the runner and the registry are not part of it
    for name in ("stats/paired.py", "study/claims.py", "study/scales.py", "reproduce.py", "study/runner.py", "store/cache.py", "plotting.py"):
        assert name not in got


def test_the_installed_version_is_the_copy_of_it(copy: Path) -> None:
    v = code_version()
    assert re.fullmatch(r"[0-9a-f]{16}", v)
    assert code_version(copy) == v
    assert compute_modules(copy) == compute_modules()


@pytest.mark.parametrize(
    ("name", "old", "new"),
    [
        # docstrings: module, function, class
        ("agent/trainer.py", '"""``train(config, seed)', '"""Edited. ``train(config, seed)'),
        ("agent/gym_trainer.py", "checked: a ``Box`` observation", "checked (edited): a ``Box`` observation"),
        ("store/result.py", '"""', '"""Edited docstring. '),
        # comments, and a comment-only line
        ("agent/trainer.py", "# episodes per kernel call", "# episodes per call of the kernel (edited)"),
        ("agent/gym_trainer.py", "from __future__ import annotations\n", "from __future__ import annotations\n# new\n"),
        # layout: a blank line and line breaks inside brackets
        ("agent/qnet.py", "import contextlib\n", "import contextlib\n\n"),
        ("agent/trainer.py", "CHUNK = 1024", "CHUNK = (\n    1024\n)"),
        # a module that no training loop imports
        ("stats/paired.py", "import math\n", "import math\n\nEDITED = 1\n"),
        ("study/claims.py", "from __future__ import annotations\n", "from __future__ import annotations\n\nEDITED = 1\n"),
    ],
)
def test_edits_that_keep_the_version(copy: Path, name: str, old: str, new: str) -> None:
    before = code_version(copy)
    edit(copy / name, old, new)
    assert code_version(copy) == before


@pytest.mark.parametrize(
    ("name", "old", "new"),
    [
        ("agent/trainer.py", "CHUNK = 1024", "CHUNK = 512"),
        ("agent/gym_trainer.py", "import math\n", "import math\n\nEDITED = 1\n"),
        ("agent/replay.py", "import numpy as np\n", "import numpy as np\n\nEDITED = 1\n"),
        ("core/config.py", "import math\n", "import math\n\nEDITED = 1\n"),
    ],
)
def test_code_edits_change_the_version(copy: Path, name: str, old: str, new: str) -> None:
    before = code_version(copy)
    edit(copy / name, old, new)
    assert code_version(copy) != before


def test_a_new_import_joins_the_compute_modules(copy: Path) -> None:
    before = code_version(copy)
    edit(copy / "agent/gym_trainer.py", "import math\n", "import math\n\nfrom paper_repro.stats import paired as stats\n")
    assert "stats/paired.py" in compute_modules(copy)
    after = code_version(copy)
    assert after != before
    edit(copy / "stats/paired.py", "import math\n", "import math\n\nEDITED = 1\n")  # now part of a run
    assert code_version(copy) != after


def test_relative_imports_are_followed(copy: Path) -> None:
    edit(copy / "agent/gym_trainer.py", "import math\n", "import math\n\nfrom ..stats import paired\nfrom ..stats.survival import KM\n")
    got = compute_modules(copy)
    assert {"stats/paired.py", "stats/survival.py"} <= set(got)


def test_registry_hash_stays_byte_based(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    before = provenance._hash_files(provenance.REGISTRY_MODULES)
    for name in provenance.REGISTRY_MODULES:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes((PACKAGE / name).read_bytes())
    monkeypatch.setattr(provenance, "_PACKAGE_DIR", tmp_path)
    assert provenance._hash_files(provenance.REGISTRY_MODULES) == before
    edit(tmp_path / "study/claims.py", "from __future__ import annotations\n", "from __future__ import annotations  # a comment\n")
    assert provenance._hash_files(provenance.REGISTRY_MODULES) != before
