"""Shared argparse pieces: one-line errors, validated argument types, and the sweep options every
command that runs experiments shares (``--scale``, ``--seeds``, ``--mazes``, ``--workers``, ...).

Every command of the package (``python -m paper_repro ...``, the experiment scripts, the
benchmark) rejects bad input with one line on stderr and exit code 2, never a usage dump or a
traceback.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from paper_repro.core.config import ConfigError, parse_maze
from paper_repro.core.paths import DEFAULT_RESULTS

__all__ = [
    "MAX_SEEDS",
    "OneLineParser",
    "add_sweep_arguments",
    "clamp_workers",
    "integer_at_least",
    "nonneg_float",
    "nonneg_int",
    "parse_seeds",
    "positive_int",
    "sweep_kwargs",
    "usable_cores",
]

MAX_SEEDS = 100_000


class OneLineParser(argparse.ArgumentParser):
    """argparse, but errors are one line (no usage dump) with exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def integer_at_least(minimum: int, message: str) -> Callable[[str], int]:
    """An argparse type accepting integers >= ``minimum``; ``message`` is formatted with ``text``."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(message.format(text=repr(text))) from None
        if v < minimum:
            raise argparse.ArgumentTypeError(message.format(text=repr(text)))
        return v

    return parse


nonneg_int = integer_at_least(0, "expected a non-negative integer, got {text}")
positive_int = integer_at_least(1, "expected a positive integer, got {text}")


def nonneg_float(text: str) -> float:
    """A finite number >= 0 (rejects nan and inf)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}") from None
    if not (math.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text!r}")
    return v


# -- seeds and command-line options ---------------------------------------------------------
_RANGE = re.compile(r"(\d+)(?:-(\d+))?")


def parse_seeds(spec: str) -> list[int]:
    """``"10"`` -> seeds 0..9; ``"100-109"``; ``"3,7,11"``; ``"0-2,5"``.

    A lone number is a count; inside a comma list numbers are seeds (one seed: ``"5-5"``).
    """
    text = spec.strip() if isinstance(spec, str) else ""
    if not text:
        raise ValueError("empty seed spec; use a count (10), a range (0-9) or a list (3,7,11)")
    items = [t.strip() for t in text.split(",")]
    if len(items) == 1 and items[0].isdigit():
        count = int(items[0])
        if count == 0:
            raise ValueError("seed spec '0' asks for zero seeds; use a count >= 1, e.g. 10")
        if count > MAX_SEEDS:
            raise ValueError(f"seed spec {text!r} asks for {count} seeds (at most {MAX_SEEDS})")
        return list(range(count))
    seeds: list[int] = []
    for item in items:
        m = _RANGE.fullmatch(item)
        if m is None:
            if re.fullmatch(r"-\d+|\d*--\d+", item):
                raise ValueError(f"seeds must be non-negative, got {item!r} in {text!r}")
            raise ValueError(f"malformed seed spec {text!r}: {item!r} is not N or A-B")
        lo = int(m.group(1))
        hi = int(m.group(2)) if m.group(2) is not None else lo
        if hi < lo:
            raise ValueError(f"reversed seed range {item!r} in {text!r}; write {hi}-{lo}")
        if len(seeds) + hi - lo + 1 > MAX_SEEDS:
            raise ValueError(f"seed spec {text!r} asks for more than {MAX_SEEDS} seeds")
        seeds.extend(range(lo, hi + 1))
    seen: set[int] = set()
    for s in seeds:
        if s in seen:
            raise ValueError(f"seed {s} appears twice in {text!r}")
        seen.add(s)
    return seeds


def _seeds_arg(text: str) -> list[int]:
    try:
        return parse_seeds(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from e


def _mazes_arg(text: str) -> list[str]:
    names = [t.strip() for t in text.split(",")]
    if not names or any(not n for n in names):
        raise argparse.ArgumentTypeError(f"empty maze name in {text!r}; use e.g. 10x10,15x15,20x20")
    for n in names:
        try:
            parse_maze(n)
        except ConfigError as e:
            raise argparse.ArgumentTypeError(str(e)) from e
    if len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"a maze appears twice in {text!r}")
    return names


_workers_arg = integer_at_least(1, "workers must be an integer >= 1, got {text}")


def usable_cores() -> int:
    """The cores this process may run on: its CPU affinity where the platform has one (a container
    or ``taskset`` may allow fewer than the machine has), else ``os.cpu_count()``."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def clamp_workers(workers: int) -> int:
    """``workers`` local worker processes, at most :func:`usable_cores` (more only add processes
    and memory: each worker holds torch and its own runs); one line on stderr when it clamps."""
    cores = usable_cores()
    if workers <= cores:
        return workers
    print(f"note: --workers {workers} > {cores} usable cores; using {cores}", file=sys.stderr)
    return cores


def _results_dir_arg(text: str) -> Path:
    path = Path(text).expanduser()
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} exists and is not a directory")
    ancestor = path.absolute().parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not path.exists() and not ancestor.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} cannot be created: {str(ancestor)!r} is not a directory")
    return path


def add_sweep_arguments(
    parser: argparse.ArgumentParser, *, default_scale: str = "full", resume: bool | str | None = False
) -> None:
    """Add the options shared by every experiment script and ``reproduce``.

    ``--seeds`` and ``--mazes`` default to None: the script applies its scale's defaults.
    ``resume`` is the default of ``args.resume``: ``--resume`` keeps stored runs, ``--fresh``
    clears the results directory first; the one not given is the default (None: a command that
    only reads stored runs, without either option; ``"ask"``: neither is the default, and
    ``args.resume`` is None when neither is given, for the command to decide).
    """
    g = parser.add_argument_group("sweep")
    g.add_argument(
        "--scale",
        choices=("quick", "full", "powered", "powered_b"),
        default=default_scale,
        help=f"experiment size (default: {default_scale})",
    )
    g.add_argument(
        "--seeds",
        type=_seeds_arg,
        default=None,
        metavar="SPEC",
        help="seeds: a count (10 = 0..9), a range (100-109) or a list (3,7,11); default: the scale's",
    )
    g.add_argument(
        "--calibration-seeds",
        type=_seeds_arg,
        default=None,
        metavar="SPEC",
        help="seeds T is calibrated on, disjoint from --seeds; default: the scale's (10000-...)",
    )
    g.add_argument(
        "--double-dip",
        action="store_true",
        help="allow calibration seeds that overlap --seeds (the old protocol, for comparison only)",
    )
    g.add_argument(
        "--mazes",
        type=_mazes_arg,
        default=None,
        metavar="LIST",
        help="comma-separated mazes, e.g. 10x10,15x15,20x20 or NxN:OBSTACLES",
    )
    g.add_argument(
        "--workers",
        type=_workers_arg,
        default=usable_cores(),
        metavar="N",
        help="parallel runs (default: the usable cores; more are clamped to them, except under dask, "
        "whose cluster decides; 1 = in-process)",
    )
    g.add_argument(
        "--results-dir",
        type=_results_dir_arg,
        default=DEFAULT_RESULTS,
        metavar="PATH",
        help=f"result cache directory (default: {DEFAULT_RESULTS})",
    )
    if resume is not None:
        _add_resume_options(g, resume)
    g.add_argument(
        "--executor",
        choices=("process", "dask"),
        default=None,
        help="where runs execute (default: process; dask with --scheduler)",
    )
    g.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="dask scheduler address, e.g. tcp://10.0.0.1:8786 (implies --executor dask)",
    )
    g.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")


def _add_resume_options(g: Any, resume: bool | str) -> None:
    keep = g.add_mutually_exclusive_group()
    ask = resume == "ask"
    keep.add_argument(
        "--resume",
        dest="resume",
        action="store_true",
        default=None if ask else resume,
        help="keep stored runs and compute only the missing ones" + (" (default)" if resume is True else ""),
    )
    keep.add_argument(
        "--fresh",
        dest="resume",
        action="store_false",
        help="clear the results directory first, then compute every run"
        + (" (one of the two is needed when the results directory holds runs)" if ask else "" if resume else " (default)"),
    )


def _require_dask(option: str) -> None:
    """A one-line error, before any work, when ``option`` asks for dask and dask.distributed is not
    installed (``make_executor`` would raise an ImportError only once the runs start)."""
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        raise ValueError(
            f"{option} runs on dask, and dask.distributed is not installed: pip install -e '.[dask]'"
        ) from None


def sweep_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """``run_sweep`` keyword arguments from parsed :func:`add_sweep_arguments` options. Local
    processes (the default executor) are at most the usable cores (:func:`clamp_workers`); under
    dask the cluster decides how many workers it runs, so ``--workers`` is passed on as given."""
    kind = args.executor or ("dask" if args.scheduler else "process")
    if kind == "process" and args.scheduler:
        raise ValueError("--scheduler needs --executor dask")
    if kind == "dask":
        _require_dask("--scheduler" if args.scheduler else "--executor dask")
    return {
        "results_dir": args.results_dir,
        "workers": clamp_workers(args.workers) if kind == "process" else args.workers,
        "executor": None if kind == "process" else kind,
        "scheduler": args.scheduler,
        "progress": args.progress,
    }
