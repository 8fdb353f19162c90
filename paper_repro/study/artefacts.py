"""Which experiment modules make up a reproduction, and how they are loaded.

An experiment module ``experiments/<name>.py`` declares ``NAME``, ``CLAIMS`` (the claim ids it
measures) and two functions, and nothing else of the machinery:

* ``measure(ctx) -> list[Measurement]``: asks the :class:`~paper_repro.study.context.Context` for runs
  and turns them into numbers keyed by claim id (the claims registry decides the verdicts);
* ``draw(ctx) -> list[Path]``: draws its figure or table from stored runs only.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from paper_repro.experiments import MODULES
from paper_repro.experiments import REPRODUCTION as EXPERIMENT_ORDER

__all__ = ["EXPERIMENT_ORDER", "load_experiment"]


def load_experiment(name: str) -> ModuleType:
    """``paper_repro.experiments.<name>`` (the file ``experiments/<name>.py``), imported by name;
    ``name`` must be one of ``paper_repro.experiments.MODULES``."""
    if name not in MODULES:
        raise ValueError(f"unknown experiment {name!r} (known: {', '.join(MODULES)})")
    return importlib.import_module(f"paper_repro.experiments.{name}")
