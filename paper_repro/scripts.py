"""The command line every ``experiments/<name>.py`` shares: ``python experiments/<name>.py
[--scale quick] [--seeds ...] [--resume | --fresh] ...``.

By default a script reuses the runs stored in the results directory (``--fresh`` clears it first).
It measures, decides (the claims registry), draws, prints one line per claim and writes
``<results>/<name>.json``. A module with options of its own defines ``add_arguments(parser)``
(their values reach it as ``ctx.options``); one that needs more than measure and draw (the
ablations) also defines ``run(ctx, args) -> int``, keeping the same options and errors.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

from paper_repro.argtypes import OneLineParser, add_sweep_arguments
from paper_repro.core.jsonsafe import json_safe
from paper_repro.store.cache import ResultStore, write_atomic
from paper_repro.study.context import Context, build_context

__all__ = ["cli_main"]


def _measure_and_save(module: ModuleType, ctx: Context, args: Any) -> int:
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
        "report": json_safe(report),
    }
    write_atomic(out, json.dumps(record, indent=1, allow_nan=False))
    print(f"wrote {out}")
    return 0


def cli_main(module: ModuleType, argv: Sequence[str] | None = None) -> int:
    """Parse the shared options (plus the module's own), build the context, run the module."""
    parser = OneLineParser(
        prog=f"experiments/{module.NAME}.py", description=(module.__doc__ or "").strip().splitlines()[0]
    )
    add_sweep_arguments(parser, resume=True)
    parser.add_argument(
        "--figures-dir",
        type=Path,
        default=None,
        help="where figures go (default: figures/ at full scale, else RESULTS/figures)",
    )
    if hasattr(module, "add_arguments"):
        module.add_arguments(parser)
    args = parser.parse_args(argv)
    run = getattr(module, "run", _measure_and_save)
    # Bad input or an unusable results directory (StoreError is an OSError): one line, exit 2.
    try:
        ctx = build_context(args)
        ctx.options = vars(args)
        if not args.resume:
            ResultStore(ctx.results_dir).clear()
        status = run(module, ctx, args) if run is _measure_and_save else run(ctx, args)
    except (ValueError, OSError) as e:
        parser.error(str(e))
    if ctx.failures:
        labels = ", ".join(s.label for s in ctx.failures)
        print(f"{len(ctx.failures)} runs failed: {labels}", file=sys.stderr)
        return 1
    return int(status)
