"""The measured coverage of the package's own intervals: a simulation study declared in advance (register A76).

A plasmode of the committed per-seed pairs of both powered sets (``expectations/powered.json``,
``powered_b.json``), with a modelled calibration effect ``min(t e^{beta z}, H)`` shared per seed
(``complete``, the complete algorithm), per index-mod-5 cluster (``draws5``, today's five draws) or
per maze (``fixed``); the package's own intervals on each simulated data set: P1 the stratified
bootstrap of seed pairs, P2 the two-level bootstrap over the draws, P3 P1 on ``fixed`` data; and the
family-wise error of Holm's labels under a swap-null. The declared parameters and rules are
``paper_repro.study.coverage.CoverageParams``; ``nox -s coverage`` writes
``expectations/coverage.json``.

    python experiments/coverage_study.py [--datasets N] [--resamples B] [--workers W] [--out PATH]
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

from paper_repro.argtypes import OneLineParser, positive_int
from paper_repro.core.jsonsafe import json_safe
from paper_repro.core.paths import DEFAULT_RESULTS
from paper_repro.store.cache import write_atomic
from paper_repro.study.coverage import CoverageParams, run_study


def main(argv: list[str] | None = None) -> int:
    p = OneLineParser(prog="experiments/coverage_study.py", description=__doc__.splitlines()[0])
    d = CoverageParams()
    p.add_argument(
        "--datasets",
        type=positive_int,
        default=d.datasets,
        help=f"data sets per scenario (declared: {d.datasets})",
    )
    p.add_argument(
        "--resamples",
        type=positive_int,
        default=d.resamples,
        help=f"bootstrap resamples (declared: {d.resamples})",
    )
    p.add_argument(
        "--workers", type=positive_int, default=1, help="worker processes (the record does not depend on it)"
    )
    p.add_argument(
        "--out",
        type=Path,
        default=DEFAULT_RESULTS / "coverage.json",
        help="the record (default: results/coverage.json)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    args: argparse.Namespace = p.parse_args(argv)
    if args.out.exists() and args.out.is_dir():
        p.error(f"--out {args.out} is a directory")
    try:  # bad input (a set missing, the populations not the declared sizes), an unwritable --out: one line
        params = replace(d, datasets=args.datasets, resamples=args.resamples)
        record = run_study(params, workers=args.workers, progress=not args.no_progress)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(args.out, json.dumps(json_safe(record), indent=1, allow_nan=False) + "\n")
    except (ValueError, OSError, KeyError) as e:
        p.error(str(e))
    for name, r in record["procedures"].items():
        verdict = "not judged" if r["passes"] is None else "passes" if r["passes"] else "fails"
        print(f"{name}: {verdict}" + "".join(f"\n  {line}" for line in r["failed"]))
    for r in record["fwer"]:
        print(f"{r['name']}: FWER {r['fwer']:.3f} (MCSE {r['mcse']:.3f})")
    print(f"wrote {args.out} ({record['runtime_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
