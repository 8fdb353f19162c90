"""The experiments: one module per figure, table or study, importable as ``paper_repro.experiments``.

This folder is installed as the subpackage ``paper_repro.experiments`` (``pyproject.toml``'s
``package-dir``), so an experiment imports another by name and ``reproduce`` imports them by name
(:func:`load_experiment`); nothing is loaded from a file path and nothing
edits ``sys.path``. Each module still runs as a script, ``python experiments/<name>.py --help``.

A module of :data:`REPRODUCTION` declares ``NAME``, ``CLAIMS`` (the claim ids it measures),
``measure(ctx)`` and ``draw(ctx)`` (``measure`` asks the context for runs and returns the claims' numbers; ``draw`` draws from stored runs only). :data:`STUDIES` are the studies
``reproduce`` does not run (each has its own ``nox`` session); :data:`CHECKS` are checks with a
command line of their own (``main(argv)``, no sweep options): two compare trainers, one measures the
coverage of the package's intervals.
"""

from __future__ import annotations

import importlib
from types import ModuleType

__all__ = ["CHECKS", "EXPERIMENT_ORDER", "MODULES", "REPRODUCTION", "STUDIES", "load_experiment"]

#: The order ``reproduce`` runs the experiments in (the paper's order).
REPRODUCTION = (
    "table1",
    "fig4_threshold_calibration",
    "fig5_step_sweep",
    "fig6_lazy",
    "table2_repetition",
    "fig7_norep",
    "fig8_combined",
    "fig9_stability",
    "fig1_repetition_example",
    "fig2_mazes",
    "fig3_network",
    "policies",
    "training_animation",  # uses policies.median_seed, a pure function: no order between them
    "controls",
    "primary_endpoints",
    "power",  # reads primary_endpoints' measurements (a pure function of the runs): no order
    "survival_curves",
    "aggregate_metrics",
    "cost_model",
    "cost_ratio",
    "claims_forest",  # from the committed summaries (expectations/)
)
#: Studies with their own sessions: ``nox -s ablations``, ``nox -s beyond`` (and its rate control),
#: ``nox -s beyond_sb3``, ``nox -s why`` (the why scale, A74).
STUDIES = ("ablations", "beyond_classic_control", "beyond_rate_control", "beyond_sb3", "why")
#: Checks with their own command line (``python experiments/<name>.py``): the numpy oracle, the fused
#: kernel, the coverage of the intervals (``nox -s coverage``).
CHECKS = ("trainer_equivalence", "kernel_equivalence", "coverage_study")
#: Every experiment module.
MODULES = (*REPRODUCTION, *STUDIES, *CHECKS)
#: The order ``reproduce`` measures the experiments in.
EXPERIMENT_ORDER = REPRODUCTION


def load_experiment(name: str) -> ModuleType:
    """``paper_repro.experiments.<name>`` (the file ``experiments/<name>.py``), imported by name;
    ``name`` must be one of :data:`MODULES`. The commands reach the experiments from here, on the top
    floor: nothing in ``paper_repro.study`` imports them."""
    if name not in MODULES:
        raise ValueError(f"unknown experiment {name!r} (known: {', '.join(MODULES)})")
    return importlib.import_module(f"paper_repro.experiments.{name}")
