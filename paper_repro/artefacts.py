"""Which experiment modules make up a reproduction, and how they are loaded.

An experiment module ``experiments/<name>.py`` declares ``NAME``, ``CLAIMS`` (the claim ids it
measures) and two functions, and nothing else of the machinery:

* ``measure(ctx) -> list[Measurement]``: asks the :class:`~paper_repro.context.Context` for runs
  and turns them into numbers keyed by claim id (the claims registry decides the verdicts);
* ``draw(ctx) -> list[Path]``: draws its figure or table from stored runs only.
"""

from __future__ import annotations

import importlib.util
import sys
from types import ModuleType

from paper_repro import paths

__all__ = ["EXPERIMENT_ORDER", "load_experiment"]

#: The order ``reproduce`` runs the experiments in (the paper's order).
EXPERIMENT_ORDER = (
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


def load_experiment(name: str) -> ModuleType:
    """Import ``experiments/<name>.py`` by path (the folder is not an installed package)."""
    mod_name = f"paper_repro_experiments.{name}"
    if mod_name in sys.modules:
        return sys.modules[mod_name]
    path = paths.EXPERIMENTS / f"{name}.py"  # read at call time (tests point it elsewhere)
    spec_ = importlib.util.spec_from_file_location(mod_name, path)
    if spec_ is None or spec_.loader is None:
        raise FileNotFoundError(path)
    module = importlib.util.module_from_spec(spec_)
    sys.modules[mod_name] = module
    try:
        spec_.loader.exec_module(module)
    except BaseException:
        del sys.modules[mod_name]
        raise
    return module
