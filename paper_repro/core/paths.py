"""Repository-anchored paths (showyourwork style): scripts work from any current directory.

The paths point into the repository checkout. pyproject packages only ``paper_repro``, so after a
non-editable ``pip install .`` they point into site-packages, where ``experiments/`` (and the
committed results, figures and expectations) do not exist: a command that needs the checkout
calls :func:`require_checkout` first.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

__all__ = [
    "DEFAULT_RESULTS",
    "EXPECTATIONS",
    "EXPERIMENTS",
    "FIGURES",
    "REPO_ROOT",
    "REPRODUCE_MD",
    "CheckoutMissing",
    "repo_relative",
    "require_checkout",
]

REPO_ROOT: Path = Path(__file__).resolve().parents[2]
FIGURES: Path = REPO_ROOT / "figures"
EXPERIMENTS: Path = REPO_ROOT / "experiments"
DEFAULT_RESULTS: Path = REPO_ROOT / "results"
REPRODUCE_MD: Path = REPO_ROOT / "REPRODUCE.md"
EXPECTATIONS: Path = REPO_ROOT / "expectations"


def repo_relative(path: str | Path) -> str:
    """``path`` relative to the checkout when it lies inside it (as records name their figures, so
    that a committed record does not carry one machine's absolute paths), else unchanged."""
    p = Path(path).resolve()
    return str(p.relative_to(REPO_ROOT)) if p.is_relative_to(REPO_ROOT) else str(path)


class CheckoutMissing(FileNotFoundError):
    """The repository checkout (``experiments/``) is not there. The message is one line."""


def require_checkout(command: str, experiments: Iterable[str]) -> None:
    """Raise :class:`CheckoutMissing` unless ``experiments/<name>.py`` exists for every name.

    Call it before ``command`` writes or computes anything. It is an OSError, so the command
    line prints it as one line and exits 2.
    """
    missing = [name for name in experiments if not (EXPERIMENTS / f"{name}.py").is_file()]
    if missing:
        raise CheckoutMissing(
            f"{command} needs the repository checkout ({EXPERIMENTS / missing[0]}.py not found: "
            "experiments/ is not installed with the package): clone the repository and run pip install -e ."
        )
