"""The command line every ``experiments/<name>.py`` shares: ``python experiments/<name>.py
[--scale quick] [--seeds ...] [--resume | --fresh] ...``.

By default a script reuses the runs stored in the results directory (``--fresh`` clears it first).
Every module follows one protocol: ``measure(ctx)`` (its claims, decided by the claims registry),
``report(ctx)`` if it has one (numbers that are no claim of the paper: a study beyond it reports
its own record there), ``draw(ctx)`` (its figures and tables). The command prints one line per
claim and writes ``<results>/<name>.json``: the experiment, its scale and seeds, its time, its
claims and its report's fields. A report's ``failed`` lines (an ``--expect`` mismatch, a sanity bar
not met) are printed and make the exit code 1. A module with options of its own defines
``add_arguments(parser)``; their values reach it as ``ctx.options``.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType

from paper_repro.argtypes import OneLineParser, add_sweep_arguments
from paper_repro.core.jsonsafe import json_safe
from paper_repro.store.cache import ResultStore, write_atomic
from paper_repro.study.context import Context, build_context

__all__ = ["cli_main"]


def _measure_and_save(module: ModuleType, ctx: Context) -> int:
    from paper_repro.report.tables import print_measurements
    from paper_repro.reproduce import run_experiment

    t0 = time.perf_counter()
    measurements, report = run_experiment(module, ctx)
    print_measurements(measurements)
    out = ctx.results_dir / f"{module.NAME}.json"
    record = {
        "experiment": module.NAME,
        "scale": ctx.protocol.name,
        "seeds": list(ctx.protocol.seeds),
        "wall_time_s": time.perf_counter() - t0,
        "claims": [m.to_dict() for m in measurements],
        **(report or {}),
    }
    write_atomic(out, json.dumps(json_safe(record), indent=1, allow_nan=False))
    print(f"wrote {out}")
    failed = record.get("failed") or []
    for line in failed:
        print(f"FAIL  {line}")
    return 1 if failed else 0


def cli_main(module: ModuleType, argv: Sequence[str] | None = None) -> int:
    """Parse the shared options (plus the module's own), build the context, measure, report and draw."""
    parser = OneLineParser(
        prog=f"experiments/{module.NAME}.py", description=(module.__doc__ or "").strip().splitlines()[0]
    )
    add_sweep_arguments(parser, resume=True)
    parser.add_argument(
        "--figures-dir",
        type=Path,
        default=None,
        help="where figures go (default: RESULTS/figures; figures/ holds the committed ones)",
    )
    if hasattr(module, "add_arguments"):
        module.add_arguments(parser)
    args = parser.parse_args(argv)
    # Bad input or an unusable results directory (StoreError is an OSError): one line, exit 2.
    try:
        ctx = build_context(args)
        ctx.options = vars(args)
        if not args.resume:
            ResultStore(ctx.results_dir).clear()
        status = _measure_and_save(module, ctx)
    except (ValueError, OSError) as e:
        parser.error(str(e))
    if ctx.failures:
        labels = ", ".join(s.label for s in ctx.failures)
        print(f"{len(ctx.failures)} runs failed: {labels}", file=sys.stderr)
        return 1
    return int(status)
