"""Sweeps: run many (config, seed) pairs in parallel, cached in a :class:`ResultStore`.

Typical use from an experiment script::

    parser = argparse.ArgumentParser()
    add_sweep_arguments(parser)
    args = parser.parse_args()
    specs = [spec(maze, "lazy", seed) for maze in args.mazes for seed in seeds]
    sweep = run_sweep(specs, **sweep_kwargs(args))

Each run is computed once: a valid stored result is loaded instead, and a finished run is saved
by the parent process as soon as it arrives (a killed sweep loses only the unfinished runs).
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import os
import re
import sys
import traceback
from collections.abc import Callable, Iterable, Iterator
from contextlib import closing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from tqdm.auto import tqdm

from paper_repro.argtypes import integer_at_least
from paper_repro.config import ConfigError, MazeConfig, TrainConfig, make_config, parse_maze
from paper_repro.maze import MazeEnv
from paper_repro.paths import DEFAULT_RESULTS
from paper_repro.provenance import code_version
from paper_repro.result import RunResult
from paper_repro.store import ResultStore, run_key
from paper_repro.trainer import seed_streams, train

__all__ = [
    "MAX_SEEDS",
    "RunSpec",
    "SweepResult",
    "add_sweep_arguments",
    "check_layouts",
    "make_executor",
    "parse_seeds",
    "run_one",
    "run_sweep",
    "spec",
    "sweep_kwargs",
]

#: A worker function: (config dict, seed) -> RunResult dict. Must be importable (module level).
RunFn = Callable[[dict[str, Any], int], dict[str, Any]]

MAX_SEEDS = 100_000
_DASK_MISSING = "the dask executor needs dask.distributed; install the dask extra: pip install -e '.[dask]'"


# -- run specifications ---------------------------------------------------------------------
@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: a maze name, a method, a seed and config overrides (sorted pairs)."""

    maze: str
    method: str
    seed: int
    overrides: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")

    def config(self) -> TrainConfig:
        return make_config(self.maze, self.method, **dict(self.overrides))

    @property
    def label(self) -> str:
        extra = "".join(f" {k}={v}" for k, v in self.overrides)
        return f"{self.maze} {self.method} seed={self.seed}{extra}"


def spec(maze: str, method: str, seed: int, **overrides: Any) -> RunSpec:
    """A :class:`RunSpec` with sorted overrides (lists become tuples, so specs stay hashable).

    Dotted keys reach nested configs: ``spec("10x10", "lazy", 0, **{"lazy.threshold": 0.01})``.
    """
    items = tuple(sorted((k, tuple(v) if isinstance(v, list) else v) for k, v in overrides.items()))
    return RunSpec(maze, method, seed, items)


@dataclass
class SweepResult:
    """What a sweep produced. ``results`` and ``failures`` follow the order of the specs."""

    results: dict[RunSpec, RunResult] = field(default_factory=dict)
    failures: dict[RunSpec, str] = field(default_factory=dict)  # spec -> traceback text
    computed: int = 0
    cached: int = 0

    @property
    def ok(self) -> bool:
        return not self.failures


# -- the worker -----------------------------------------------------------------------------
def _init_worker() -> None:
    """Process-pool initializer: one torch thread per worker process."""
    torch.set_num_threads(1)


def run_one(config: dict[str, Any], seed: int) -> dict[str, Any]:
    """Train one run from plain data; returns ``RunResult.to_dict()`` (works on any executor)."""
    torch.set_num_threads(1)
    return train(TrainConfig.from_dict(config), seed).to_dict()


# -- executors ------------------------------------------------------------------------------
class _DaskExecutor(cf.Executor):
    """A dask client's executor that also closes the client (and its local cluster) on shutdown."""

    def __init__(self, client: Any, cluster: Any | None) -> None:
        self._client = client
        self._cluster = cluster
        self._executor = client.get_executor(pure=False)

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future:
        return self._executor.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._executor.shutdown(wait=wait and not cancel_futures)
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()


def make_executor(kind: str, workers: int, scheduler: str | None = None) -> cf.Executor:
    """``"process"``: a local process pool; ``"dask"``: a dask cluster (``scheduler`` address, or a
    new ``LocalCluster`` of ``workers`` single-threaded processes). The caller shuts it down."""
    workers = _check_workers(workers)
    if kind == "process":
        return cf.ProcessPoolExecutor(max_workers=workers, initializer=_init_worker)
    if kind == "dask":
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError as e:
            raise ImportError(_DASK_MISSING) from e
        if scheduler:
            return _DaskExecutor(Client(scheduler), None)
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True)
        return _DaskExecutor(Client(cluster), cluster)
    raise ValueError(f"unknown executor {kind!r}; choose 'process' or 'dask'")


def _check_workers(workers: int | None) -> int:
    if workers is None:
        return os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    return workers


# -- the sweep ------------------------------------------------------------------------------
def run_sweep(
    specs: Iterable[RunSpec],
    *,
    results_dir: Path | str,
    workers: int | None = None,
    executor: cf.Executor | str | None = None,
    scheduler: str | None = None,
    resume: bool = True,
    progress: bool = True,
    desc: str = "runs",
    run_fn: RunFn = run_one,
) -> SweepResult:
    """Run every spec once, loading the runs already stored in ``results_dir``.

    ``executor``: an Executor you own (not shut down here), or ``"process"`` / ``"dask"`` (made
    with :func:`make_executor` and shut down here), or None: a process pool of ``workers``
    processes, or in-process when ``workers == 1``. ``resume=False`` clears the store first.
    A run that raises is recorded in ``failures`` (and ``results_dir/failures/<key>.txt``); the
    sweep goes on. Store errors (disk full, permissions) abort the sweep.
    """
    workers = _check_workers(workers)
    if isinstance(executor, str) and executor not in ("process", "dask"):
        raise ValueError(f"unknown executor {executor!r}; choose 'process' or 'dask'")
    specs = list(specs)
    for s in specs:
        if not isinstance(s, RunSpec):
            raise TypeError(f"run_sweep expects RunSpec items, got {type(s).__name__}")
    store = ResultStore(results_dir)
    if not resume:
        store.clear()
    version = code_version()

    # Deduplicate by key: specs that resolve to the same config and seed run once.
    keys: dict[RunSpec, str] = {}
    jobs: dict[str, tuple[RunSpec, TrainConfig]] = {}
    for s in specs:
        config = s.config()
        key = keys[s] = run_key(config, s.seed, version)
        jobs.setdefault(key, (s, config))

    done: dict[str, RunResult] = {}
    failed: dict[str, str] = {}
    for key, (s, config) in jobs.items():
        stored = store.load(config, s.seed, version)
        if stored is not None:
            done[key] = stored
    n_cached = len(done)
    todo = {key: job for key, job in jobs.items() if key not in done}

    bar = tqdm(total=len(todo), desc=desc, unit="run", disable=not progress, dynamic_ncols=True)
    bar.set_postfix(cached=n_cached, failed=0)
    with bar, closing(_execute(todo, run_fn, workers, executor, scheduler)) as outcomes:
        for key, outcome in outcomes:
            s, config = todo[key]
            if not isinstance(outcome, str):  # a result dict: check it, then save at once
                try:
                    result = RunResult.from_dict(outcome)
                    if run_key(result.config, result.seed, version) != key:
                        raise ValueError(f"the worker returned a result of another run than {s.label}")
                except (KeyError, TypeError, ValueError, AttributeError) as e:
                    outcome = "".join(traceback.format_exception(e))
                else:
                    store.save(result, version)
                    store.clear_failure(key)
                    done[key] = result
            if isinstance(outcome, str):
                failed[key] = outcome
                path = store.save_failure(key, _describe(s, config, version), outcome)
                last = outcome.strip().splitlines()[-1] if outcome.strip() else "error"
                bar.write(f"run failed: {s.label}: {last} (traceback in {path})", file=sys.stderr)
                bar.set_postfix(cached=n_cached, failed=len(failed))
            bar.update()

    sweep = SweepResult(computed=len(todo) - len(failed), cached=n_cached)
    for s in specs:
        key = keys[s]
        if key in done:
            sweep.results[s] = done[key]
        elif key in failed:
            sweep.failures[s] = failed[key]
    return sweep


def _describe(s: RunSpec, config: TrainConfig, version: str) -> str:
    config_json = json.dumps(config.to_dict(), sort_keys=True)
    return f"run: {s.label}\nseed: {s.seed}\ncode_version: {version}\nconfig: {config_json}"


def _execute(
    todo: dict[str, tuple[RunSpec, TrainConfig]],
    run_fn: RunFn,
    workers: int,
    executor: cf.Executor | str | None,
    scheduler: str | None,
) -> Iterator[tuple[str, dict[str, Any] | str]]:
    """Yield ``(key, result dict)`` or ``(key, traceback text)`` as runs finish."""
    if not todo:
        return
    if executor is None and (workers == 1 or len(todo) == 1):
        yield from _execute_inline(todo, run_fn)
        return
    own = not isinstance(executor, cf.Executor)
    if own:
        kind = "process" if executor is None else str(executor)
        n = min(workers, len(todo)) if kind == "process" else workers
        executor = make_executor(kind, n, scheduler)
    assert isinstance(executor, cf.Executor)
    futures: dict[cf.Future, str] = {}
    clean = False
    try:
        for key, (s, config) in todo.items():
            futures[executor.submit(run_fn, config.to_dict(), s.seed)] = key
        for future in cf.as_completed(futures):
            try:
                outcome: dict[str, Any] | str = future.result()
            except Exception as e:
                outcome = "".join(traceback.format_exception(e))
            yield futures[future], outcome
        clean = True
    finally:
        if not clean:  # interrupted or a store error: drop the queued runs
            for future in futures:
                future.cancel()
        if own:
            executor.shutdown(wait=clean, cancel_futures=not clean)


def _execute_inline(todo: dict[str, tuple[RunSpec, TrainConfig]], run_fn: RunFn) -> Iterator[tuple[str, Any]]:
    threads = torch.get_num_threads()
    try:
        for key, (s, config) in todo.items():
            try:
                outcome: dict[str, Any] | str = run_fn(config.to_dict(), s.seed)
            except Exception as e:
                outcome = "".join(traceback.format_exception(e))
            yield key, outcome
    finally:
        torch.set_num_threads(threads)


def check_layouts(mazes: Iterable[str], seeds: Iterable[int]) -> None:
    """Raise :class:`ConfigError` if a maze cannot be laid out (a path from start to goal) for a
    seed, so that a sweep over a too dense maze fails before any run instead of once per run.

    Draws each layout as :func:`~paper_repro.trainer.train` does (the seed's ``layout`` stream);
    a few ms per (maze, seed), which every run of the sweep pays anyway.
    """
    seeds = list(seeds)
    for maze in mazes:
        size, n_obstacles = parse_maze(maze)
        env = MazeEnv(config=MazeConfig(size=size, n_obstacles=n_obstacles))
        for seed in seeds:
            try:
                env.reset(seed=int(seed_streams(seed)["layout"].generate_state(1)[0]))
            except ConfigError as e:
                raise ConfigError(f"maze {maze} with seed {seed}: {e}") from None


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


def add_sweep_arguments(parser: argparse.ArgumentParser, *, default_scale: str = "full") -> None:
    """Add the options shared by every experiment script and ``reproduce``.

    ``--seeds`` and ``--mazes`` default to None: the script applies its scale's defaults.
    """
    g = parser.add_argument_group("sweep")
    g.add_argument(
        "--scale",
        choices=("quick", "full"),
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
        "--mazes",
        type=_mazes_arg,
        default=None,
        metavar="LIST",
        help="comma-separated mazes, e.g. 10x10,15x15,20x20 or NxN:OBSTACLES",
    )
    g.add_argument(
        "--workers",
        type=_workers_arg,
        default=os.cpu_count() or 1,
        metavar="N",
        help="parallel runs (default: CPU count; 1 = in-process)",
    )
    g.add_argument(
        "--results-dir",
        type=_results_dir_arg,
        default=DEFAULT_RESULTS,
        metavar="PATH",
        help=f"result cache directory (default: {DEFAULT_RESULTS})",
    )
    g.add_argument(
        "--resume",
        action="store_true",
        help="keep stored runs and compute only the missing ones (default: start afresh)",
    )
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


def sweep_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """``run_sweep`` keyword arguments from parsed :func:`add_sweep_arguments` options."""
    kind = args.executor or ("dask" if args.scheduler else "process")
    if kind == "process" and args.scheduler:
        raise ValueError("--scheduler needs --executor dask")
    return {
        "results_dir": args.results_dir,
        "workers": args.workers,
        "executor": None if kind == "process" else kind,
        "scheduler": args.scheduler,
        "resume": args.resume,
        "progress": args.progress,
    }
