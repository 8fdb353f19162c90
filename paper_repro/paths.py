"""Repository-anchored paths (showyourwork style): scripts work from any current directory."""

from __future__ import annotations

from pathlib import Path

__all__ = ["DEFAULT_RESULTS", "EXPECTATIONS", "EXPERIMENTS", "FIGURES", "REPO_ROOT", "REPRODUCE_MD"]

REPO_ROOT: Path = Path(__file__).resolve().parent.parent
FIGURES: Path = REPO_ROOT / "figures"
EXPERIMENTS: Path = REPO_ROOT / "experiments"
DEFAULT_RESULTS: Path = REPO_ROOT / "results"
REPRODUCE_MD: Path = REPO_ROOT / "REPRODUCE.md"
EXPECTATIONS: Path = REPO_ROOT / "expectations"
