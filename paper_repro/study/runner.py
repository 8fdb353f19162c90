"""Sweeps: run many (config, seed) pairs in parallel, cached in a :class:`ResultStore`.

Typical use::

    specs = [spec(maze, "lazy", seed) for maze in ("10x10", "15x15") for seed in range(10)]
    sweep = run_sweep(specs, results_dir="results", workers=2)
    sweep.results[specs[0]].summary()

Each run is computed once: a valid stored result is loaded instead, and a finished run is saved
by the parent process as soon as it arrives (a killed sweep loses only the unfinished runs). The
command-line options that build these arguments are in :mod:`paper_repro.argtypes`.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import multiprocessing as mp
import sys
import traceback
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from paper_repro.agent.trainer import train, warm_up
from paper_repro.argtypes import usable_cores
from paper_repro.core.config import (
    ConfigError,
    DQNConfig,
    GymConfig,
    MazeConfig,
    TrainConfig,
    check_seed,
    make_config,
    parse_maze,
)
from paper_repro.core.sb3_config import SB3Config
from paper_repro.store.cache import ResultStore, run_key
from paper_repro.store.provenance import code_version
from paper_repro.store.result import RunResult

__all__ = [
    "RunSpec",
    "SweepResult",
    "check_layouts",
    "make_executor",
    "run_sweep",
    "spec",
    "stored_results",
]

#: A worker function: (config, seed) -> RunResult. Must be importable (module level).
RunFn = Callable[[Any, int], RunResult]

_DASK_MISSING = "the dask executor needs dask.distributed; install the dask extra: pip install -e '.[dask]'"


# -- run specifications ---------------------------------------------------------------------
@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: its config (the maze's, a Gymnasium task's or an SB3 study run's) and seed
    (``label`` names it in progress and error lines)."""

    config: TrainConfig | GymConfig | SB3Config
    seed: int
    label: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "seed", check_seed(self.seed))  # a numpy integer becomes an int
        if not isinstance(self.config, (DQNConfig, SB3Config)):
            raise TypeError(f"config must be a TrainConfig, GymConfig or SB3Config, got {type(self.config).__name__}")


def spec(maze: str, method: str, seed: int, **overrides: Any) -> RunSpec:
    """The run of ``make_config(maze, method, **overrides)`` with ``seed``.

    Dotted keys reach nested configs: ``spec("10x10", "lazy", 0, **{"lazy.threshold": 0.01})``.
    """
    extra = "".join(f" {k}={v}" for k, v in sorted(overrides.items()))
    return RunSpec(make_config(maze, method, **overrides), seed, f"{maze} {method} seed={seed}{extra}")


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
    """Process-pool initializer: one torch thread per worker process (the worker function is
    :func:`~paper_repro.agent.trainer.train` itself; config and result travel by pickle between
    processes, never to disk)."""
    import torch

    torch.set_num_threads(1)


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


def make_executor(kind: str, workers: int, scheduler: str | None = None, *, fork: bool = False) -> cf.Executor:
    """``"process"``: a local process pool, one torch thread per worker (``fork``: its processes
    forked from this one, so they see this process's state; the platform's default start method
    otherwise); ``"dask"``: a dask cluster (``scheduler`` address, or a new ``LocalCluster`` of
    ``workers`` single-threaded processes). The caller shuts it down. The package's one place that
    starts worker processes."""
    workers = _check_workers(workers)
    if kind == "process":
        context = mp.get_context("fork") if fork else None
        return cf.ProcessPoolExecutor(max_workers=workers, initializer=_init_worker, mp_context=context)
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
        return usable_cores()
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
    run_fn: RunFn = train,
    version: str | None = None,
    fork: bool = False,
) -> SweepResult:
    """Run every spec once, loading the runs already stored in ``results_dir``.

    ``executor``: an Executor you own (not shut down here), or ``"process"`` / ``"dask"`` (made
    with :func:`make_executor` and shut down here), or None: a process pool of ``workers``
    processes, or in-process when ``workers == 1`` (``fork``: see :func:`make_executor`); the
    specs run in the order given (a process pool takes its tasks in submission order).
    ``resume=False`` clears the store first. ``version``: what the runs are keyed on besides
    config and seed (default: the training code's :func:`code_version`).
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
    version = code_version() if version is None else version

    # Deduplicate by key: specs with the same config and seed run once; stored runs are loaded.
    keys = {s: run_key(s.config, s.seed, version) for s in specs}
    jobs: dict[str, RunSpec] = {}
    for s, key in keys.items():
        jobs.setdefault(key, s)
    done: dict[str, RunResult] = {}
    for key, s in jobs.items():
        stored = store.load(s.config, s.seed, version)
        if stored is not None:
            done[key] = stored
    n_cached = len(done)
    todo = {key: s for key, s in jobs.items() if key not in done}
    failed: dict[str, str] = {}

    inline = executor is None and (workers == 1 or len(todo) <= 1)
    own = not inline and not isinstance(executor, cf.Executor)
    if run_fn is train and todo:
        # compile (or load) the kernels of every variant the runs use, once, here, before any timed
        # run: forked workers inherit them, other workers load them from numba's cache
        warm_up([s.config for s in todo.values() if isinstance(s.config, TrainConfig)], strict=False)
    if own:
        kind = "process" if executor is None else str(executor)
        executor = make_executor(kind, min(workers, len(todo)) if kind == "process" else workers, scheduler, fork=fork)
    futures: dict[cf.Future, str] = {}
    clean = False
    bar = tqdm(total=len(todo), desc=desc, unit="run", disable=not progress, dynamic_ncols=True)
    bar.set_postfix(cached=n_cached, failed=0)
    try:
        if inline:
            outcomes: Iterator[tuple[str, RunResult | str]] = (
                (key, _call(run_fn, s)) for key, s in todo.items()
            )
        else:
            assert isinstance(executor, cf.Executor)
            futures = {executor.submit(run_fn, s.config, s.seed): key for key, s in todo.items()}
            outcomes = ((futures[f], _outcome(f)) for f in cf.as_completed(futures))
        with bar:
            for key, outcome in outcomes:
                s = todo[key]
                if isinstance(outcome, RunResult) and run_key(outcome.config, outcome.seed, version) != key:
                    outcome = f"ValueError: the worker returned a result of another run than {s.label}"
                if isinstance(outcome, RunResult):  # save at once: a killed sweep keeps it
                    store.save(outcome, version)
                    store.clear_failure(key)
                    done[key] = outcome
                else:
                    failed[key] = outcome
                    path = store.save_failure(key, _describe(s, version), outcome)
                    last = outcome.strip().splitlines()[-1] if outcome.strip() else "error"
                    bar.write(f"run failed: {s.label}: {last} (traceback in {path})", file=sys.stderr)
                    bar.set_postfix(cached=n_cached, failed=len(failed))
                bar.update()
        clean = True
    finally:
        if not clean:  # interrupted or a store error: drop the queued runs
            for future in futures:
                future.cancel()
        if own:
            assert isinstance(executor, cf.Executor)
            executor.shutdown(wait=clean, cancel_futures=not clean)

    sweep = SweepResult(computed=len(todo) - len(failed), cached=n_cached)
    for s, key in keys.items():
        if key in done:
            sweep.results[s] = done[key]
        elif key in failed:
            sweep.failures[s] = failed[key]
    return sweep


def stored_results(
    specs: Iterable[RunSpec], results_dir: Path | str, version: str | None = None
) -> dict[RunSpec, RunResult]:
    """The runs of ``specs`` stored in ``results_dir`` (under ``version``, default the training
    code's), running nothing and writing nothing; a spec not stored is left out."""
    store = ResultStore(results_dir, writable=False)
    version = code_version() if version is None else version
    got = {s: store.load(s.config, s.seed, version) for s in specs}
    return {s: r for s, r in got.items() if r is not None}


def _call(run_fn: RunFn, s: RunSpec) -> RunResult | str:
    """``run_fn`` in this process with one torch thread; a traceback text if it raises (torch's
    thread count restored)."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return _checked(run_fn(s.config, s.seed))
    except Exception as e:
        return "".join(traceback.format_exception(e))
    finally:
        torch.set_num_threads(threads)


def _outcome(future: cf.Future) -> RunResult | str:
    try:
        return _checked(future.result())
    except Exception as e:
        return "".join(traceback.format_exception(e))


def _checked(result: Any) -> RunResult:
    if not isinstance(result, RunResult):
        raise TypeError(f"a run function must return a RunResult, got {type(result).__name__}")
    return result


def _describe(s: RunSpec, version: str) -> str:
    config_json = json.dumps(s.config.to_dict(), sort_keys=True)
    return f"run: {s.label}\nseed: {s.seed}\ncode_version: {version}\nconfig: {config_json}"


def check_layouts(mazes: Iterable[str], seeds: Iterable[int]) -> None:
    """Raise :class:`ConfigError` if a maze cannot be laid out (a path from start to goal) for a
    seed, so that a sweep over a too dense maze fails before any run instead of once per run.

    Draws each layout as :func:`~paper_repro.agent.trainer.train` does (the seed's ``layout`` stream);
    a few ms per (maze, seed), which every run of the sweep pays anyway.
    """
    from paper_repro.agent.trainer import seed_streams
    from paper_repro.env.maze import MazeEnv

    seeds = list(seeds)
    for maze in mazes:
        size, n_obstacles = parse_maze(maze)
        env = MazeEnv(config=MazeConfig(size=size, n_obstacles=n_obstacles))
        for seed in seeds:
            try:
                env.reset(seed=int(seed_streams(seed)["layout"].generate_state(1)[0]))
            except ConfigError as e:
                raise ConfigError(f"maze {maze} with seed {seed}: {e}") from None


