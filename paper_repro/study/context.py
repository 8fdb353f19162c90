"""The :class:`Context` an experiment module is handed: the runs of one invocation (computed once,
cached on disk, shared between experiments), the calibrated lazy thresholds, and where figures go.

Offline (``figures``), the context only reads the results directory: a run that is not stored is an
error (:class:`MissingRuns`), and nothing is written there.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from paper_repro.core.config import LAZY_METHODS, TrainConfig
from paper_repro.core.paths import FIGURES
from paper_repro.store.cache import ResultStore
from paper_repro.store.result import RunResult
from paper_repro.study.check import COMMITTED_SUMMARIES
from paper_repro.study.measures import calibrate_threshold
from paper_repro.study.runner import RunSpec, check_layouts, run_sweep, spec, stored_results
from paper_repro.study.scales import SCALES, Protocol

__all__ = [
    "COMMITTED_SUMMARIES",
    "Context",
    "MissingRuns",
    "PlanNeedsRuns",
    "UndeclaredRun",
    "build_context",
    "committed_summary",
    "is_full",
]


class MissingRuns(RuntimeError):
    """Offline mode (figures only) found runs that are not stored."""


class PlanNeedsRuns(RuntimeError):
    """Building a spec list inside :meth:`Context.planning` needed a run not run yet."""


class UndeclaredRun(RuntimeError):
    """A measurement read a run the reproduction's plan does not declare (after :meth:`Context.seal`)."""


@dataclass
class Context:
    """Runs, thresholds and the figures directory shared by the experiments of one invocation.

    ``sweep``: the keyword arguments of :func:`~paper_repro.study.runner.run_sweep` (``results_dir``,
    ``workers``, ``executor``, ``scheduler``, ``progress``).
    """

    protocol: Protocol
    sweep: dict[str, Any]
    offline: bool = False
    figures_dir: Path = FIGURES
    _results: dict[RunSpec, RunResult] = field(default_factory=dict)
    failures: dict[RunSpec, str] = field(default_factory=dict)
    _calibrated: dict[str, Any] = field(default_factory=dict)
    options: dict[str, Any] = field(default_factory=dict)
    """An experiment script's own command-line options (its ``add_arguments``), by name."""
    _memo: dict[str, Any] = field(default_factory=dict)
    _planning: bool = False
    _sealed: bool = False
    _extra: bool = False

    def seal(self) -> None:
        """From now on a run this context does not hold is an error (:class:`UndeclaredRun`), not a
        run to train: ``reproduce`` seals the context once the plan's runs are in, so a measurement
        that reads a run the plan does not declare fails in one line instead of training it."""
        self._sealed = True

    @contextlib.contextmanager
    def extra_runs(self) -> Iterator[None]:
        """Inside it a sealed context trains what it lacks: an experiment's own run outside the
        plan's set (the training animation's rerun with policy snapshots), named where it is asked for."""
        self._extra, before = True, self._extra
        try:
            yield
        finally:
            self._extra = before

    @contextlib.contextmanager
    def planning(self) -> Iterator[None]:
        """Inside it, building specs reads only the runs this context already holds and starts none
        (:meth:`run` raises :class:`PlanNeedsRuns`): the reproduction builds each phase's spec list
        (the lazy arms' T, the matched N, the yoked rates) from the runs of the phases before."""
        self._planning, before = True, self._planning
        try:
            yield
        finally:
            self._planning = before

    @property
    def results_dir(self) -> Path:
        return Path(self.sweep["results_dir"])

    @property
    def results(self) -> dict[RunSpec, RunResult]:
        """Every run this context holds (computed or loaded), by spec."""
        return dict(self._results)

    # -- runs -------------------------------------------------------------------------------
    def spec(self, maze: str, method: str, seed: int, **overrides: Any) -> RunSpec:
        return spec(maze, method, seed, **{**dict(self.protocol.overrides), **overrides})

    def specs(self, method: str, mazes: Sequence[str] | None = None, **overrides: Any) -> list[RunSpec]:
        mazes = self.protocol.mazes if mazes is None else mazes
        return [self.spec(m, method, s, **overrides) for m in mazes for s in self.protocol.seeds_for(m)]

    def run(self, specs: Sequence[RunSpec], desc: str = "runs") -> dict[RunSpec, RunResult]:
        """Results of ``specs``, computing the ones not stored, in the order given (inside
        :meth:`planning`: the ones this context holds, or :class:`PlanNeedsRuns`)."""
        todo = [s for s in specs if s not in self._results]
        if self._planning:
            pending = [s for s in todo if s not in self.failures]
            if pending:
                raise PlanNeedsRuns(
                    f"building the spec list needs {len(pending)} runs not run yet (first: {pending[0].label}); "
                    "run the phase they belong to first"
                )
            todo = []
        if todo and self._sealed and not self._extra:
            pending = [s for s in todo if s not in self.failures]
            if pending:
                raise UndeclaredRun(
                    f"a measurement read {len(pending)} runs the plan does not declare (first: {pending[0].label}); "
                    "declare them in paper_repro.study.plan"
                )
            todo = []
        if todo and self.offline:
            self._results.update(self._trimmed(self._load_stored(todo)))
        elif todo:
            sweep = run_sweep(todo, **self.sweep, resume=True, desc=desc)
            self._results.update(self._trimmed(sweep.results))
            self.failures.update(sweep.failures)
        return {s: self._results[s] for s in specs if s in self._results}

    def _trimmed(self, results: dict[RunSpec, RunResult]) -> dict[RunSpec, RunResult]:
        """The runs as the context keeps them: a run followed past the scale's budget (the primary
        endpoints' arms) keeps its per-episode records only up to its fixed episode budget, all
        that any experiment reads of them (its counters stay whole; the stored file is complete).
        A followed run on 20x20 can have hundreds of thousands of episodes, and a powered scale
        holds about a hundred such runs."""
        budget = self.budget
        for r in results.values():
            if isinstance(r.config, TrainConfig) and r.config.max_env_steps > budget:
                keep = max(r.config.min_episodes, 1)
                r.episodes = {k: v[:keep] for k, v in r.episodes.items()}
        return results

    def _load_stored(self, specs: Sequence[RunSpec]) -> dict[RunSpec, RunResult]:
        got = stored_results(specs, self.results_dir)
        missing = [s for s in specs if s not in got]
        if missing:
            raise MissingRuns(
                f"{len(missing)} runs are not stored in {self.results_dir} (first: {missing[0].label}); "
                "run the experiment first"
            )
        return got

    def by_seed(
        self, method: str, maze: str, *, seeds: Sequence[int] | None = None, **overrides: Any
    ) -> list[RunResult | None]:
        """Runs of one arm in seed order (None where a run failed): the pairing unit. ``seeds``:
        the evaluation seeds of the protocol for that maze unless given."""
        seeds = self.protocol.seeds_for(maze) if seeds is None else seeds
        return self.results_of([self.spec(maze, method, s, **overrides) for s in seeds], f"{maze} {method}")

    def results_of(self, specs: Sequence[RunSpec | None], desc: str = "runs") -> list[RunResult | None]:
        """The runs of ``specs`` in their order (None for a None spec or a failed run)."""
        got = self.run([s for s in specs if s is not None], desc=desc)
        return [None if s is None else got.get(s) for s in specs]

    # -- the calibration (Fig 4's, §4.2; its draws, A65; the complete algorithm, A71) ---------------
    def calibration_unit(self, maze: str, seed: int | None = None, draw: int | None = None) -> tuple[int, ...]:
        """The calibration seeds whose traditional runs give a T: evaluation ``seed``'s own (A71) or its
        draw's block (A65); for a calibration seed, the unit it belongs to; for ``draw`` d, block d (under
        the complete algorithm: the unit of the maze's d-th evaluation seed). Neither: the only one."""
        p = self.protocol
        if seed is None:
            if draw is None:
                if p.calibration_per_seed or p.calibration_draws != 1:
                    raise ValueError("several calibrations: name the seed (or draw) whose T is meant")
                draw = 0
            return p.calibration_seeds_of(maze, p.seeds_for(maze)[draw]) if p.calibration_per_seed else p.calibration_blocks()[draw]
        if seed in p.seeds_for(maze):
            return p.calibration_seeds_of(maze, seed)
        if p.calibration_per_seed:
            i = (seed - p.calibration_start) // p.calibration_per_seed
            if seed >= p.calibration_start and i < len(p.seeds_for(maze)):
                return p.calibration_seeds_of(maze, p.seeds_for(maze)[i])
        else:
            for block in p.calibration_blocks():
                if seed in block:
                    return block
        raise ValueError(f"seed {seed} is neither an evaluation nor a calibration seed of {maze}")

    def calibration_spec(self, maze: str, method: str, seed: int, **overrides: Any) -> RunSpec:
        """A run on a calibration seed: it records the Fig 4/9 signals where the seed is one of the
        protocol's signal seeds (A63, A71)."""
        signals = {"record_signals": True} if seed in self.protocol.signal_seeds(maze) else {}
        return self.spec(maze, method, seed, **signals, **overrides)

    def calibration_arm(self, method: str, maze: str, draw: int = 0, **overrides: Any) -> list[RunResult | None]:
        """``method``'s runs on calibration draw ``draw``'s seeds (``draw`` 0: the signal seeds, whose
        runs record the Fig 4/9 signals, A63), in seed order; a lazy method takes each seed's own T."""
        p = self.protocol
        seeds = p.signal_seeds(maze) if draw == 0 else self.calibration_unit(maze, draw=draw)
        specs = [self.calibration_spec(maze, method, s, **self.method_overrides(method, maze, seed=s, **overrides))
                 for s in seeds]  # fmt: skip
        return self.results_of(specs, f"{maze} {method} calibration")

    def _unit_runs(self, maze: str, unit: Sequence[int], **overrides: Any) -> list[RunResult]:
        specs = [self.calibration_spec(maze, "traditional", s, **overrides) for s in unit]
        return [r for r in self.results_of(specs, f"{maze} calibration") if r is not None]

    def calibration_runs(self, maze: str, draw: int = 0, **overrides: Any) -> list[RunResult]:
        """The traditional runs of calibration draw ``draw``'s seeds, which its T is read from."""
        return self._unit_runs(maze, self.calibration_unit(maze, draw=draw), **overrides)

    def _unit_threshold(self, maze: str, unit: Sequence[int], signal: str = "td_loss", **overrides: Any) -> float:
        key = repr((maze, signal, tuple(unit), sorted(overrides.items())))
        if key not in self._calibrated:
            self._calibrated[key] = calibrate_threshold(self._unit_runs(maze, unit, **overrides), signal)["T"]
        return float(self._calibrated[key])

    def threshold(self, maze: str, signal: str = "td_loss", draw: int = 0, **overrides: Any) -> float:
        """T for ``maze`` from calibration draw ``draw``: calibrated on its traditional runs' record of
        the lazy ``signal`` (with ``overrides`` applied to those runs, as an ablation variant needs)."""
        return self._unit_threshold(maze, self.calibration_unit(maze, draw=draw), signal, **overrides)

    def threshold_of(self, maze: str, seed: int, signal: str = "td_loss", **overrides: Any) -> float:
        """T for evaluation (or calibration) ``seed`` of ``maze``: its calibration unit's (A65, A71)."""
        return self._unit_threshold(maze, self.calibration_unit(maze, seed=seed), signal, **overrides)

    def thresholds(self, maze: str) -> list[float]:
        """T of every calibration draw of ``maze`` (under the complete algorithm, of every evaluation seed)."""
        p = self.protocol
        if p.calibration_per_seed:
            return [self.threshold_of(maze, s) for s in p.seeds_for(maze)]
        return [self.threshold(maze, draw=d) for d in range(p.calibration_draws)]

    def pooled_threshold(self, maze: str) -> float:
        """T from every calibration run of ``maze``'s pool together (the sensitivity row of A71)."""
        return self._unit_threshold(maze, self.protocol.calibration_pool(maze))

    def draw_of(self, maze: str, seed: int | None) -> int:
        """The calibration draw ``seed`` takes its T from (``seed`` None: the only draw); under the
        complete algorithm an evaluation seed's own index (its unit is its own, A71)."""
        p = self.protocol
        if seed is None:
            if p.calibration_draws != 1 or p.calibration_per_seed:
                raise ValueError(f"{p.calibration_draws} calibration draws: name the seed whose T is meant")
            return 0
        if seed in p.seeds_for(maze):
            return p.seeds_for(maze).index(seed) if p.calibration_per_seed else p.draw_of(maze, seed)
        if not p.calibration_per_seed:
            for d, block in enumerate(p.calibration_blocks()):
                if seed in block:
                    return d  # a calibration seed: its own draw's T
        unit = self.calibration_unit(maze, seed=seed)
        return (unit[0] - p.calibration_start) // p.calibration_per_seed

    def method_overrides(
        self, method: str, maze: str, *, seed: int | None = None, draw: int | None = None, t_factor: float = 1.0,
        **common: Any,
    ) -> dict[str, Any]:  # fmt: skip
        """The overrides of ``method``'s arm on ``maze`` for ``seed`` (or calibration ``draw``):
        ``common`` (an ablation variant's; its ``lazy.*`` keys reach the lazy methods only) plus, for
        the lazy methods, the T of the seed's calibration (its draw's, A65, or its own, A71) under the
        same overrides (Fig 4), times ``t_factor`` (the dose-response of the why, A68)."""
        base = {k: v for k, v in common.items() if not k.startswith("lazy.")}
        if method not in LAZY_METHODS:
            return base  # the lazy settings do not touch these arms, which keeps their runs shared
        signal = common.get("lazy.signal", "td_loss")
        unit = self.calibration_unit(maze, seed=seed, draw=draw)
        return {**common, "lazy.threshold": round(t_factor * self._unit_threshold(maze, unit, signal, **base), 6)}

    def arm_specs(self, method: str, maze: str, *, followed: bool = False, t_factor: float = 1.0,
                  **common: Any) -> list[RunSpec]:  # fmt: skip
        """One spec per evaluation seed of ``maze``: ``method`` with each seed's
        :meth:`method_overrides` (and, ``followed``, the budgets of the arms followed to the horizon)."""
        extra = self.follow_budget if followed and method in LAZY_METHODS else {}
        return [
            self.spec(maze, method, s, **self.method_overrides(method, maze, seed=s, t_factor=t_factor, **common), **extra)
            for s in self.protocol.seeds_for(maze)
        ]

    def arm(self, method: str, maze: str, **common: Any) -> list[RunResult | None]:
        """The runs of ``method`` on ``maze`` (:meth:`arm_specs`), in seed order."""
        return self.results_of(self.arm_specs(method, maze, **common), f"{maze} {method}")

    # -- the tuned fixed schedule (A73), the A/A control (A72), the pooled-T row (A71) --------------
    def follow_budget_for(self, train_every: int = 1) -> dict[str, int]:
        """The budgets of a fixed-interval arm followed to the horizon: ``claims.follow_factor(N)`` ×
        the scale's env steps and episodes (A73); N = 1 needs none (its budget costs the horizon)."""
        from paper_repro.study.claims import follow_factor

        if train_every == 1:
            return {}
        f = follow_factor(train_every)
        return {"max_env_steps": f * self.budget, "max_episodes": f * self._traditional_config.max_episodes}

    def fixed_overrides(self, train_every: int) -> dict[str, int]:
        """The overrides of a fixed interval ``train_every`` followed to the horizon (A73)."""
        return {"train_every": train_every, **self.follow_budget_for(train_every)} if train_every != 1 else {}

    def fixed_spec(self, maze: str, method: str, seed: int, train_every: int) -> RunSpec:
        """``method`` (traditional or norep) every ``train_every`` steps, followed to the horizon (A73)."""
        return self.spec(maze, method, seed, **self.fixed_overrides(train_every))

    def grid_spec(self, maze: str, train_every: int, seed: int) -> RunSpec:
        """The tuning grid's arm N on tuning ``seed`` (A73); N = 1 is the seed's calibration run."""
        if train_every == 1:
            return self.calibration_spec(maze, "traditional", seed)
        return self.fixed_spec(maze, "traditional", seed, train_every)

    def tuning(self, maze: str) -> dict[str, Any]:
        """The tuned fixed schedule of ``maze`` (A73): the tuning seeds, and per ρ the mean restricted
        compute to solve of every grid arm on them and N*, the smallest (a tie: the smaller N)."""
        from paper_repro.study.claims import RHOS, TUNING_GRID
        from paper_repro.study.endpoints import compute_to_solve

        key = repr(("tuning", maze))
        if key not in self._calibrated:
            seeds = self.protocol.tuning_pool(maze)
            runs = {n: [r for r in self.results_of([self.grid_spec(maze, n, s) for s in seeds], f"{maze} tuning N={n}")
                        if r is not None] for n in TUNING_GRID}  # fmt: skip
            out: dict[str, Any] = {"seeds": list(seeds), "grid": list(TUNING_GRID)}
            for name, rho in RHOS.items():
                means = {n: sum(compute_to_solve(r, rho, self.budget)[0] for r in rs) / len(rs)
                         for n, rs in runs.items() if rs}  # fmt: skip
                out[name] = {"mean_compute": {str(n): v for n, v in means.items()},
                             "n_star": min(means, key=lambda n: (means[n], n))}  # fmt: skip
            self._calibrated[key] = out
        return self._calibrated[key]

    def n_star(self, maze: str, rho: str) -> int:
        """N* of ``maze`` at cost ratio ``rho`` (a key of ``claims.RHOS``; A73)."""
        return int(self.tuning(maze)[rho]["n_star"])

    def tuned_specs(self, arm: str, maze: str, rho: str) -> list[RunSpec]:
        """The evaluation seeds' runs of a tuned arm (A73): ``fixed`` (traditional every N*) or
        ``norep_fixed`` (no repetition every N*), followed to the horizon."""
        method = {"fixed": "traditional", "norep_fixed": "norep"}[arm]
        n = self.n_star(maze, rho)
        return [self.fixed_spec(maze, method, s, n) for s in self.protocol.seeds_for(maze)]

    def tuned(self, arm: str, maze: str, rho: str) -> list[RunResult | None]:
        return self.results_of(self.tuned_specs(arm, maze, rho), f"{maze} {arm} N*")

    def aa_specs(self, maze: str) -> list[RunSpec]:
        """The A/A control (A72): traditional on the seed's other exploration and replay streams."""
        return [self.spec(maze, "traditional", s, stream=1) for s in self.protocol.seeds_for(maze)]

    def aa(self, maze: str) -> list[RunResult | None]:
        return self.results_of(self.aa_specs(maze), f"{maze} A/A")

    def pooled_t_specs(self, maze: str) -> list[RunSpec]:
        """Lazy followed to the horizon at the set's pooled T (the sensitivity row of A71)."""
        t = round(self.pooled_threshold(maze), 6)
        return [self.spec(maze, "lazy", s, **{"lazy.threshold": t}, **self.follow_budget) for s in self.protocol.seeds_for(maze)]

    def pooled_t(self, maze: str) -> list[RunResult | None]:
        return self.results_of(self.pooled_t_specs(maze), f"{maze} lazy at the pooled T")

    def matched_interval(self, method: str, maze: str, draw: int = 0) -> int:
        """The control arm's N for ``method`` (lazy or combined) on ``maze`` and calibration draw
        ``draw``: the method's realised mean training interval on that draw's seeds, Σ env steps /
        Σ updates, rounded (A33)."""
        key = repr(("matched", method, maze, draw))
        if key not in self._calibrated:
            runs = self.calibration_arm(method, maze, draw, **self.method_overrides(method, maze, draw=draw))
            steps = sum(r.counters["env_steps"] for r in runs if r is not None)
            updates = sum(r.counters["updates"] for r in runs if r is not None)
            self._calibrated[key] = max(1, round(steps / updates)) if updates else 1
        return int(self._calibrated[key])

    def control_arm(self, control: str, maze: str, seed: int | None = None) -> tuple[str, dict[str, Any]]:
        """(method, overrides) of a control arm of ``scales.CONTROLS`` for ``seed``: the fixed-N
        schedule (a matched N from the seed's calibration draw), with no repetition removal for the
        lazy method's controls and with it for the combined one's."""
        from paper_repro.study.scales import CONTROLS

        _, method, n = CONTROLS[control]
        every = self.matched_interval(method, maze, self.draw_of(maze, seed)) if n == "matched" else int(n)
        return ("traditional" if method == "lazy" else "norep", {"train_every": every} if every != 1 else {})

    def control_specs(self, control: str, maze: str) -> list[RunSpec]:
        """The control arm's spec for every evaluation seed of ``maze``."""
        out = []
        for s in self.protocol.seeds_for(maze):
            method, ov = self.control_arm(control, maze, s)
            out.append(self.spec(maze, method, s, **ov))
        return out

    def control(self, control: str, maze: str) -> list[RunResult | None]:
        """The runs of :meth:`control_specs`, in seed order."""
        return self.results_of(self.control_specs(control, maze), f"{maze} {control}")

    @property
    def unit_costs(self) -> Any:
        from paper_repro.stats.cost_model import load_unit_costs

        return load_unit_costs()

    def modelled(self, r: RunResult, point: str = "solved", *, with_eval: bool = False) -> float:
        """Modelled seconds of ``r`` up to ``point`` with the committed unit costs (cost_model)."""
        from paper_repro.stats.cost_model import modelled_seconds

        return modelled_seconds(r, self.unit_costs, point, with_eval=with_eval)

    # -- the primary endpoints' arms (register A54, A55) ---------------------------------------
    @property
    def budget(self) -> int:
        """The scale's env-step budget B (the traditional arm's): the equal-compute horizon's base, read
        from the built config of that arm."""
        return self._traditional_config.max_env_steps

    @functools.cached_property
    def _traditional_config(self) -> TrainConfig:
        """The config a traditional run of the scale is built with (its first maze; the budgets are
        the same on every maze), built once per context."""
        config = self.spec(self.protocol.mazes[0], "traditional", 0).config
        assert isinstance(config, TrainConfig)
        return config

    @property
    def follow_steps(self) -> int:
        """The env-step cap of the arms followed to the horizon: ``claims.FOLLOW_FACTOR`` × B."""
        from paper_repro.study.claims import FOLLOW_FACTOR

        return FOLLOW_FACTOR * self.budget

    @property
    def follow_budget(self) -> dict[str, int]:
        """The budgets of the arms followed to the horizon: ``claims.FOLLOW_FACTOR`` × the scale's
        env steps and × its episodes."""
        from paper_repro.study.claims import FOLLOW_FACTOR

        episodes = self._traditional_config.max_episodes
        return {"max_env_steps": self.follow_steps, "max_episodes": FOLLOW_FACTOR * episodes}

    def followed(self, method: str, maze: str, t_factor: float = 1.0) -> list[RunResult | None]:
        """``method``'s arm followed to the equal-compute horizon, in seed order: the lazy methods with
        the larger budgets (:attr:`follow_budget`); the others train every step, so their budget
        already costs the horizon and their arm is the usual one."""
        return self.results_of(self.arm_specs(method, maze, followed=True, t_factor=t_factor), f"{maze} {method}")

    def yoked_specs(self, maze: str, t_factor: float = 1.0) -> list[RunSpec | None]:
        """Per seed, the yoked control of the followed lazy run (at T × ``t_factor``): the
        traditional method trained at exactly that run's realised updates per env step
        (``schedules.Rate``, A55), followed to the horizon too; None where the lazy run failed."""
        from paper_repro.study.endpoints import realised_rate

        out: list[RunSpec | None] = []
        for seed, r in zip(self.protocol.seeds_for(maze), self.followed("lazy", maze, t_factor), strict=True):
            rate = realised_rate(r) if r is not None else float("nan")
            ok = rate == rate and 0 < rate <= 1
            out.append(
                self.spec(maze, "traditional", seed, train_rate=round(rate, 12), **self.follow_budget)
                if ok
                else None
            )
        return out

    def yoked(self, maze: str, t_factor: float = 1.0) -> list[RunResult | None]:
        """The runs of :meth:`yoked_specs`, in seed order."""
        return self.results_of(self.yoked_specs(maze, t_factor), f"{maze} yoked")

    def memo(self, key: str, compute: Callable[[], Any]) -> Any:
        """``compute()`` once per context under ``key``: an experiment's statistics that both its
        ``report`` and its ``draw`` need (a bootstrap is not worth computing twice)."""
        if key not in self._memo:
            self._memo[key] = compute()
        return self._memo[key]

    def savefig(self, fig: Any, name: str) -> list[Path]:
        from paper_repro.plotting import save

        return save(fig, self.figures_dir / name)


def build_context(args: argparse.Namespace, *, offline: bool = False) -> Context:
    """The context of parsed sweep options (:func:`paper_repro.argtypes.add_sweep_arguments`).

    Fails before any run, and before anything is written, on an unusable results directory or a
    maze that cannot be laid out for a seed (``StoreError`` / ``ConfigError``, one line each).
    """
    from paper_repro.argtypes import sweep_kwargs

    protocol = SCALES[args.scale]
    if args.seeds is not None:
        protocol = replace(protocol, seeds=tuple(args.seeds))
    if getattr(args, "calibration_seeds", None) is not None:
        if protocol.calibration_per_seed:  # each seed's own k from the first given (A71)
            cal, k = tuple(args.calibration_seeds), protocol.calibration_per_seed
            need = k * max(len(protocol.seeds_for(m)) for m in protocol.mazes)
            if len(cal) < need or cal != tuple(range(cal[0], cal[0] + len(cal))):
                raise ValueError(
                    f"the {protocol.name} scale gives each evaluation seed its own {k} calibration seeds (A71): "
                    f"--calibration-seeds must be a range of at least {need} consecutive seeds"
                )
        cal = tuple(args.calibration_seeds)  # in the scale's draws, or the most that split them evenly
        if protocol.calibration_per_seed:
            protocol = replace(protocol, calibration_seeds=cal, calibration_start=cal[0])
        else:
            draws = max(d for d in range(1, protocol.calibration_draws + 1) if len(cal) % d == 0)
            protocol = replace(protocol, calibration_seeds=cal, calibration_draws=draws)
    if args.mazes is not None:
        protocol = replace(protocol, mazes=tuple(args.mazes))
    calibration = sorted({c for m in protocol.mazes for c in protocol.calibration_pool(m)})
    overlap = sorted(set(protocol.seeds) & set(calibration))
    if overlap and not getattr(args, "double_dip", False):
        raise ValueError(
            f"calibration seeds overlap the evaluation seeds (e.g. {overlap[0]}): T would be fitted on the "
            "runs it is compared on; choose disjoint --seeds and --calibration-seeds"
        )
    kwargs = sweep_kwargs(args)
    ResultStore(kwargs["results_dir"], writable=not offline)
    check_layouts(protocol.mazes, (*protocol.seeds, *calibration))
    figures_dir = getattr(args, "figures_dir", None)
    if figures_dir is None:  # the committed figures/ only when asked (reproduce --update-expectations)
        committed = getattr(args, "update_expectations", False) and is_full(protocol)
        figures_dir = FIGURES if committed else Path(kwargs["results_dir"]) / "figures"
    return Context(protocol, kwargs, offline=offline, figures_dir=Path(figures_dir))


def is_full(protocol: Protocol) -> bool:
    """The paper's protocol on the committed seeds: its figures are the committed ``figures/``
    (written there only by ``reproduce`` / ``figures --update-expectations``)."""
    return protocol.name == "full" and protocol.seeds == SCALES["full"].seeds


# COMMITTED_SUMMARIES (defined in check.py, which the light ``check`` command imports): each scale's
# committed summary under ``expectations/``, the reference ``check`` compares a summary of that scale
# with; ``reproduce`` writes it only with ``--update-expectations`` (the maintainers' reruns).


def committed_summary(protocol: Protocol) -> str | None:
    """The file under ``expectations/`` a run of ``protocol`` is committed as, if it is one: a scale
    of :data:`COMMITTED_SUMMARIES` on its own seeds, calibration seeds and mazes."""
    name = COMMITTED_SUMMARIES.get(protocol.name)
    same = protocol.name in SCALES and (protocol.seeds, protocol.calibration_seeds, protocol.mazes) == (
        SCALES[protocol.name].seeds, SCALES[protocol.name].calibration_seeds, SCALES[protocol.name].mazes
    )
    return name if same else None
