"""The measured coverage of the package's own intervals: a simulation study declared in advance (register A76).

A plasmode of the committed per-seed pairs of both powered sets (``expectations/powered.json``,
``powered_b.json``), with a modelled calibration effect ``min(t e^{beta z}, H)`` shared per seed
(``complete``, the complete algorithm), per index-mod-5 cluster (``draws5``, today's five draws) or
per maze (``fixed``); the package's own intervals on each simulated data set: P1 the stratified
bootstrap of seed pairs, P2 the two-level bootstrap over the draws, P3 P1 on ``fixed`` data, P4 the BCa interval on P1's data and resamples
(register A78); and the family-wise error of Holm's labels under a swap-null. The declared
parameters and rules are ``paper_repro.study.coverage.CoverageParams``; ``nox -s coverage`` writes
``expectations/coverage.json``. ``--procedures P4 --merge-into expectations/coverage.json`` runs
P4's scenarios only and adds them to the committed record (its other records kept as they ran).

    python experiments/coverage_study.py [--datasets N] [--resamples B] [--workers W] [--out PATH]
        [--procedures P1,P4] [--merge-into PATH]
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, replace
from pathlib import Path

from paper_repro.argtypes import OneLineParser, positive_int
from paper_repro.core.jsonsafe import json_safe
from paper_repro.core.paths import DEFAULT_RESULTS
from paper_repro.store.cache import write_atomic
from paper_repro.study.coverage import ROLES, CoverageParams, merge_records, run_study


def procedure_list(text: str) -> tuple[str, ...]:
    """A comma-separated list of the study's procedures (argparse type)."""
    got = tuple(x.strip() for x in text.split(",") if x.strip())
    bad = [x for x in got if x not in ROLES]
    if not got or bad:
        raise argparse.ArgumentTypeError(f"unknown procedure {', '.join(bad) or repr(text)} (known: {', '.join(ROLES)})")
    return got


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
    p.add_argument(
        "--procedures",
        type=procedure_list,
        default=None,
        help=f"run only these procedures' scenarios and swap-nulls, comma-separated ({', '.join(ROLES)}; default all)",
    )
    p.add_argument(
        "--merge-into",
        type=Path,
        default=None,
        help="then add the run's records to this record of the same study and rewrite it (its other records kept)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    args: argparse.Namespace = p.parse_args(argv)
    for opt, path in (("--out", args.out), ("--merge-into", args.merge_into)):
        if path is not None and path.exists() and path.is_dir():
            p.error(f"{opt} {path} is a directory")
    params = replace(d, datasets=args.datasets, resamples=args.resamples)
    base = None
    if args.merge_into is not None:  # checked before the run: a record of this study, readable
        try:
            base = json.loads(args.merge_into.read_text())
            merge_records(base, {"params": json_safe({**asdict(params), "family_level": params.family_level}),
                                 "scenarios": [], "fwer": [], "runtime_s": 0.0, "workers": 0,
                                 "load_average": {}, "provenance": {}})  # fmt: skip
        except (ValueError, OSError, KeyError, TypeError) as e:
            p.error(f"--merge-into {args.merge_into}: {e}")
    try:  # bad input (a set missing, the populations not the declared sizes), an unwritable --out: one line
        record = run_study(params, roles=args.procedures, workers=args.workers, progress=not args.no_progress)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(args.out, json.dumps(json_safe(record), indent=1, allow_nan=False) + "\n")
        if base is not None:
            record = merge_records(base, json.loads(args.out.read_text()))
            write_atomic(args.merge_into, json.dumps(json_safe(record), indent=1, allow_nan=False) + "\n")
    except (ValueError, OSError, KeyError) as e:
        p.error(str(e))
    for name, r in record["procedures"].items():
        verdict = "not judged" if r["passes"] is None else "passes" if r["passes"] else "fails"
        print(f"{name}: {verdict}" + "".join(f"\n  {line}" for line in r["failed"]))
    for r in record["fwer"]:
        print(f"{r['name']}: FWER {r['fwer']:.3f} (MCSE {r['mcse']:.3f})")
    for r in record["scenarios"] + record["fwer"]:
        if "percentile_check_matches" in r:
            print(f"{r['name']}: percentile intervals of the same resamples match {r['data_of']}: "
                  f"{r['percentile_check_matches']}")  # fmt: skip
    runtime = record["later_runs"][-1]["runtime_s"] if base is not None else record["runtime_s"]
    print(f"wrote {args.out}" + (f" and {args.merge_into}" if base is not None else "") + f" ({runtime:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
