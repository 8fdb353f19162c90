"""What a reproduction runs at each scale: seeds, mazes, the step sweep and budgets, declared
before any measurement."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

# -- the seeds T is calibrated on (register A30, A58) -------------------------------------------------
#: The seeds T is calibrated on (Fig 4, §4.2): disjoint from every scale's evaluation seeds, so that
#: the threshold is never fitted on the runs it is then compared on (register A30). A scale that
#: calibrates on n seeds uses the first n.
CALIBRATION_SEEDS: tuple[int, ...] = tuple(range(10_000, 10_100))
#: The second powered seed set's own calibration seeds (register A58): set B calibrates T and the
#: matched N afresh, so that the replication includes the calibration's variance.
CALIBRATION_SEEDS_B: tuple[int, ...] = tuple(range(20_000, 20_100))

# -- the matched controls' arms (register A33) ----------------------------------------------------------
#: Control arm -> (what it is, the method it is compared with, its fixed-N arm). ``matched`` trains every
#: N steps with N = the realised mean interval (env steps / updates) of the compared lazy method on the
#: calibration seeds, per maze, rounded (register A33).
CONTROLS: dict[str, tuple[str, str, str]] = {
    "matched": ("lazy vs fixed N matched to lazy's realised interval", "lazy", "matched"),
    "fixed6": ("lazy vs fixed N = C2 = 6", "lazy", "6"),
    "fixed2": ("lazy vs fixed N = C1 = 2", "lazy", "2"),
    "combined_matched": (
        "combined vs no repetition at a fixed N matched to combined's interval",
        "combined",
        "matched",
    ),
    "combined_fixed6": ("combined vs no repetition at fixed N = 6", "combined", "6"),
}


__all__ = [
    "CALIBRATION_SEEDS",
    "CALIBRATION_SEEDS_B",
    "CONTROLS",
    "MAZE_IDS",
    "MAZE_KEYS",
    "MAZE_KEYS_AND_MEAN",
    "PAPER_MAZES",
    "PAPER_SWEEP",
    "POWERED_CALIBRATION_DRAWS",
    "POWERED_CONTROLS",
    "POWERED_SEEDS",
    "POWERED_SWEEP",
    "SB3_ORDER_SEED",
    "SB3_SCALES",
    "SCALES",
    "SWEEP_ORDER_SEED",
    "WHY_BUDGET",
    "WHY_FACTORS",
    "WHY_MAZE",
    "WHY_SEEDS",
    "WHY_SEEDS_NEEDED",
    "Protocol",
    "SB3Scale",
]

#: The paper's three mazes (§4.1) in size order, and the short id each has in claim ids.
PAPER_MAZES = ("10x10", "15x15", "20x20")
MAZE_IDS: dict[str, str] = {"10x10": "10", "15x15": "15", "20x20": "20"}
#: The mazes' ids in claim ids, and with the mean over the mazes: the one spelling every module reads.
MAZE_KEYS: tuple[str, ...] = tuple(MAZE_IDS.values())
MAZE_KEYS_AND_MEAN: tuple[str, ...] = (*MAZE_KEYS, "mean")


#: The seed of the order the runs of a reproduction are executed in (``plan.sweep_order``).
SWEEP_ORDER_SEED = 20_261_215


#: The step sweep of Fig 5 (the paper's N = 1..10) and the fixed N of the controls fixed2 / fixed6 (A33).
PAPER_SWEEP: tuple[int, ...] = tuple(range(1, 11))
#: The dose-response of the "why" (A68): lazy followed to the horizon at T times these factors, each
#: with its yoked control, on :data:`WHY_MAZE` (factor 1 is the primary followed arm itself).
WHY_FACTORS: tuple[float, ...] = (0.5, 2.0)
WHY_MAZE = "15x15"


@dataclass(frozen=True)
class Protocol:
    """What a scale runs. ``overrides`` apply to every run of the scale. T (and the matched N) is
    calibrated ``calibration_draws`` times, each on its own block of consecutive
    ``calibration_seeds`` (:meth:`calibration_blocks`), and evaluation seed i of a maze takes block
    i mod ``calibration_draws`` (:meth:`draw_of`, register A65)."""

    name: str
    seeds: tuple[int, ...]
    mazes: tuple[str, ...]
    sweep_n: tuple[int, ...]
    overrides: tuple[tuple[str, Any], ...] = ()
    n_resamples: int = 19_999
    """Resamples of every bootstrap whose interval decides a label (A64)."""
    calibration_seeds: tuple[int, ...] = CALIBRATION_SEEDS[:10]
    calibration_draws: int = 1
    """Independent calibrations of T, each on ``len(calibration_seeds) // calibration_draws`` seeds (A65)."""
    maze_seeds: tuple[tuple[str, int], ...] = ()
    """Mazes that run only the first n of ``seeds`` (the powered scale's per-maze counts)."""
    controls: tuple[str, ...] = tuple(CONTROLS)
    """The control arms of :data:`CONTROLS` the scale runs (A33, A69)."""
    why_factors: tuple[float, ...] = ()
    """The dose-response's T factors on :data:`WHY_MAZE` besides 1 (A68); () runs none."""
    calibration_per_seed: int = 0
    """The complete algorithm (A71): k > 0 = evaluation seed i of a maze (its index among the maze's
    seeds) takes T from its own k calibration seeds ``calibration_start + k i + j``, j < k, shared with
    no other seed (:meth:`calibration_seeds_of`); 0 = the blocks of ``calibration_seeds`` (A30, A65)."""
    calibration_start: int = 0
    """The first calibration seed of the per-seed pool (A71)."""
    tuning_seeds: int = 0
    """The tuned fixed schedule (A73): per maze, N* is chosen on the first this many seeds of the
    calibration pool (the N = 1 arm is their calibration run); 0 = no tuned arm."""
    aa_mazes: tuple[str, ...] = ()
    """The mazes of the A/A control (A72): traditional against traditional on other streams."""
    pooled_t: bool = False
    """The sensitivity row of A71: lazy followed at T fixed to the set's pooled calibration."""
    arm_set: str = "paper"
    """What the evaluation seeds run: ``paper`` (every arm of the reproduction) or ``why`` (lazy
    followed, the dose-response and the yoked controls only: the why scale, A74)."""
    reps: int = 2000
    """rliable's bootstrap replications (``experiments/aggregate_metrics.py``, descriptive). The quick
    scale (the plumbing, no claim reads it) draws 200: rliable's P(improvement) runs one
    Mann-Whitney test per task and replication, most of a quick reproduction's analysis time."""

    def __post_init__(self) -> None:
        if self.calibration_draws < 1 or len(self.calibration_seeds) % self.calibration_draws:
            raise ValueError(
                f"{len(self.calibration_seeds)} calibration seeds do not split into {self.calibration_draws} equal blocks"
            )
        unknown = set(self.controls) - set(CONTROLS)
        if unknown:
            raise ValueError(f"unknown control arms {sorted(unknown)}")
        if self.calibration_per_seed < 0 or self.tuning_seeds < 0:
            raise ValueError("calibration_per_seed and tuning_seeds must be >= 0")
        if self.tuning_seeds and not self.calibration_per_seed:
            raise ValueError("the tuned fixed schedule (A73) is tuned on the per-seed calibration pool (A71)")
        if self.calibration_per_seed and any(CONTROLS[c][2] == "matched" for c in self.controls):
            raise ValueError("a matched control's N is read off calibration draws (A33): not under the complete algorithm")
        if self.arm_set not in ("paper", "why"):
            raise ValueError(f"unknown arm set {self.arm_set!r}")

    def seeds_for(self, maze: str) -> tuple[int, ...]:
        """The evaluation seeds of ``maze``: the first n of ``seeds`` if ``maze_seeds`` names it."""
        n = dict(self.maze_seeds).get(maze)
        return self.seeds if n is None else self.seeds[:n]

    def calibration_blocks(self) -> tuple[tuple[int, ...], ...]:
        """The calibration seeds split into ``calibration_draws`` blocks of consecutive seeds."""
        k = len(self.calibration_seeds) // self.calibration_draws
        return tuple(self.calibration_seeds[d * k : (d + 1) * k] for d in range(self.calibration_draws))

    def draw_of(self, maze: str, seed: int) -> int:
        """The calibration draw evaluation ``seed`` of ``maze`` takes its T from: its index among the
        maze's seeds, mod the number of draws (A65)."""
        return self.seeds_for(maze).index(seed) % self.calibration_draws

    def calibration_seeds_of(self, maze: str, seed: int) -> tuple[int, ...]:
        """The calibration seeds evaluation ``seed`` of ``maze`` takes its T from: its own k seeds
        under the complete algorithm (A71), else its draw's block (A65)."""
        k = self.calibration_per_seed
        if k:
            i = self.seeds_for(maze).index(seed)
            return tuple(range(self.calibration_start + k * i, self.calibration_start + k * (i + 1)))
        return self.calibration_blocks()[self.draw_of(maze, seed)]

    def calibration_pool(self, maze: str) -> tuple[int, ...]:
        """Every calibration seed of ``maze``, in order (A30, A71)."""
        if self.calibration_per_seed:
            return tuple(c for s in self.seeds_for(maze) for c in self.calibration_seeds_of(maze, s))
        return self.calibration_seeds

    def tuning_pool(self, maze: str) -> tuple[int, ...]:
        """The seeds N* is tuned on (A73): the first :attr:`tuning_seeds` of the calibration pool."""
        return self.calibration_pool(maze)[: self.tuning_seeds]

    def signal_seeds(self, maze: str) -> tuple[int, ...]:
        """The calibration seeds whose runs record the Fig 4/9 signals (A63, A71): the first draw's
        block, or under the complete algorithm the calibration seeds of the maze's first two
        evaluation seeds (10 at k = 5)."""
        if self.calibration_per_seed:
            return self.calibration_pool(maze)[: 2 * self.calibration_per_seed]
        return self.calibration_blocks()[0]

    def served_by(self, maze: str, draw: int) -> tuple[int, ...]:
        """The evaluation seeds of ``maze`` that take their T from ``draw``."""
        return tuple(s for i, s in enumerate(self.seeds_for(maze)) if i % self.calibration_draws == draw)


#: The powered scale's seed counts (register A34): per maze, the smallest n at which a paired t-test
#: has 80 % power to detect the paper's Fig 6 and Fig 8 effect at the spread of the full run's modelled
#: times (seeds 0-9, w = per-seed difference / traditional mean): 10x10 needs 107 (sd of w 1.75 and
#: 1.71), 15x15 33 (0.93, 0.76), 20x20 9 (0.40, 0.47); at least 30 on every maze. Computed once from
#: expectations/full.json before any powered run (REPRODUCE.md, "Powered scale").
POWERED_SEEDS = {"10x10": 107, "15x15": 33, "20x20": 30}
#: The powered sets' calibrations (A65): 5 draws of 10 seeds each, from the set's own pool.
POWERED_CALIBRATION_DRAWS = 5
#: What the powered sets run of the step sweep and the controls (A69): N = 1, 2 and 6 (the fixed
#: controls), and the fixed controls only (the matched ones are superseded by the yoked control, A55).
POWERED_SWEEP: tuple[int, ...] = (1, 2, 6)
POWERED_CONTROLS: tuple[str, ...] = ("fixed6", "fixed2", "combined_fixed6")
#: The complete algorithm's calibration seeds per evaluation seed (A71): 5 in the powered sets and the
#: why scale, 3 in the quick scale (the plumbing).
CALIBRATION_PER_SEED = 5
QUICK_CALIBRATION_PER_SEED = 3
#: The tuned fixed schedule's tuning seeds per maze (A73): the calibration seeds of the first 6
#: evaluation seeds at k = 5.
TUNING_SEEDS = 30
#: The A/A control's mazes (A72): the two where the traditional arm solves often enough to matter.
AA_MAZES: tuple[str, ...] = ("10x10", "15x15")

# -- the why scale (A74, A75), declared before its runs ----------------------------------------------
#: Seeds per maze at which the ±WHY_MARGIN equivalence of the yoked contrast has 80 % power (A75), from
#: the pooled powered sets' per-seed yoked values (``paper_repro.study.why_design.seeds_needed``; a
#: test ties these to it): the larger over rho = 2 and 32.
WHY_SEEDS_NEEDED: dict[str, int] = {"10x10": 15759, "15x15": 314, "20x20": 192}
#: The why scale's budget in evaluation seeds per maze (A75).
WHY_BUDGET: dict[str, int] = {"10x10": 4000, "15x15": 400, "20x20": 250}
#: The seeds the why scale runs per maze: the need within the budget, never fewer than the pooled sets.
_POOLED_SEEDS = {m: 2 * n for m, n in {"10x10": 107, "15x15": 33, "20x20": 30}.items()}
WHY_SEEDS: dict[str, int] = {m: max(_POOLED_SEEDS[m], min(WHY_SEEDS_NEEDED[m], WHY_BUDGET[m])) for m in WHY_BUDGET}


#: full = the paper's protocol (one calibration of 10 seeds, A30); quick = the same artefacts on 3
#: seeds with a 30,000-step budget, each calibrated on its own 3 seeds (A71); powered = the full
#: protocol on enough seeds (POWERED_SEEDS): set A = seeds 1000- each calibrated on its own 5 seeds
#: from 10000, set B (``powered_b``, disjoint) = seeds 2000- on its own from 20000 (A71); why = the
#: why scale (A74).
def _powered(name: str, first_seed: int, pool: tuple[int, ...]) -> Protocol:
    """A powered seed set: :data:`POWERED_SEEDS` per maze from ``first_seed`` (A34), the paper's
    protocol, each evaluation seed calibrated on its own :data:`CALIBRATION_PER_SEED` seeds of the
    set's pool from ``pool[0]`` (A58, A71), the tuned fixed schedule (A73), the A/A control (A72), the
    pooled-T sensitivity row (A71), the dose-response of the why (A68) and without the arms no claim
    of it reads (A69)."""
    most = max(POWERED_SEEDS.values())
    return Protocol(
        name,
        tuple(range(first_seed, first_seed + most)),
        PAPER_MAZES,
        POWERED_SWEEP,
        (("min_episodes", 300),),
        calibration_seeds=tuple(range(pool[0], pool[0] + CALIBRATION_PER_SEED * most)),
        maze_seeds=tuple((m, n) for m, n in POWERED_SEEDS.items() if n < most),
        controls=POWERED_CONTROLS,
        why_factors=WHY_FACTORS,
        calibration_per_seed=CALIBRATION_PER_SEED,
        calibration_start=pool[0],
        tuning_seeds=TUNING_SEEDS,
        aa_mazes=AA_MAZES,
        pooled_t=True,
    )


def _why() -> Protocol:
    """The why scale (A74, A75): a fresh seed set from 5000, each seed calibrated on its own
    :data:`CALIBRATION_PER_SEED` seeds from 50000 (A71), :data:`WHY_SEEDS` per maze; lazy followed to
    the horizon and its yoked control on every maze, the T x 1/2 and x 2 dose-response on
    :data:`WHY_MAZE`."""
    most = max(WHY_SEEDS.values())
    return Protocol(
        "why",
        tuple(range(5000, 5000 + most)),
        PAPER_MAZES,
        (1,),
        (("min_episodes", 300),),
        calibration_seeds=tuple(range(50_000, 50_000 + CALIBRATION_PER_SEED * most)),
        maze_seeds=tuple((m, n) for m, n in WHY_SEEDS.items() if n < most),
        controls=(),
        why_factors=WHY_FACTORS,
        calibration_per_seed=CALIBRATION_PER_SEED,
        calibration_start=50_000,
        arm_set="why",
    )


SCALES: dict[str, Protocol] = {
    "full": Protocol("full", tuple(range(10)), PAPER_MAZES, PAPER_SWEEP, (("min_episodes", 300),)),
    "quick": Protocol(
        "quick",
        (0, 1, 2),
        PAPER_MAZES,
        (1, 2, 3, 4, 6, 8, 10),
        (("min_episodes", 300), ("max_env_steps", 30_000)),
        n_resamples=1999,
        calibration_seeds=CALIBRATION_SEEDS[: 3 * QUICK_CALIBRATION_PER_SEED],
        why_factors=WHY_FACTORS,
        reps=200,
        controls=POWERED_CONTROLS,
        calibration_per_seed=QUICK_CALIBRATION_PER_SEED,
        calibration_start=CALIBRATION_SEEDS[0],
        tuning_seeds=QUICK_CALIBRATION_PER_SEED,
        aa_mazes=AA_MAZES,
        pooled_t=True,
    ),
    "powered": _powered("powered", 1000, CALIBRATION_SEEDS),
    "powered_b": _powered("powered_b", 2000, CALIBRATION_SEEDS_B),
    "why": _why(),
}


# -- the Stable-Baselines3 study (experiments/beyond_sb3.py; register A59-A61), declared before its runs --
@dataclass(frozen=True)
class SB3Scale:
    """What one scale of the SB3 study runs. ``n_timesteps`` None = the zoo entry's own budget
    (``n_timesteps`` of rl_zoo3's dqn.yml); ``net_arch`` None = the zoo's network. Evaluations every
    ``budget // eval_points`` env steps (A42: budget / 50)."""

    name: str
    envs: tuple[str, ...]
    seeds: tuple[int, ...]
    calibration_seeds: tuple[int, ...]
    n_timesteps: int | None = None
    net_arch: tuple[int, ...] | None = None
    eval_points: int = 50
    eval_episodes: int = 10
    reps: int = 2000  # rliable bootstrap replications
    n_resamples: int = 9999  # BCa resamples of the paired comparisons
    grid: int = 40  # points of the curves against updates and seconds


#: The seed of the evaluation sweep's order: seed blocks in seed order, each block every (env, arm) of its
#: seed in an order drawn from ``default_rng([SB3_ORDER_SEED, seed])`` (A61).
SB3_ORDER_SEED = 20_261_217
#: full: the zoo's budget and network on four envs, 10 evaluation seeds per arm, T and r calibrated on
#: one calibration seed per env (A59-A61; how its committed record was run, in four sweeps each stopped
#: by a deadline declared before it, is in docs/history.md, "The study inside Stable-Baselines3").
#: quick: the plumbing for CI (2 envs, 3,000 steps, a [64, 64] network, 2 seeds): not an answer.
SB3_SCALES: dict[str, SB3Scale] = {
    "full": SB3Scale("full", ("CartPole-v1", "Acrobot-v1", "MountainCar-v0", "LunarLander-v3"),
                     tuple(range(10)), CALIBRATION_SEEDS[:1]),
    "quick": SB3Scale("quick", ("CartPole-v1", "Acrobot-v1"), (0, 1), CALIBRATION_SEEDS[:1],
                      n_timesteps=3000, net_arch=(64, 64), eval_points=6, reps=200, n_resamples=999, grid=12),
}  # fmt: skip


# -- the classic-control study (own trainer on RL Zoo's tasks; A40-A43) --------------------------
#: Its envs: RL Zoo's DQN classic-control tasks.
CLASSIC_ENVS = ("CartPole-v1", "Acrobot-v1", "MountainCar-v0")


@dataclass(frozen=True)
class ClassicScale:
    """What one scale of the classic-control study (``experiments/beyond_classic_control.py``, A40-A43)
    runs, declared before any run."""

    seeds: tuple[int, ...]
    calibration_seeds: tuple[int, ...]
    envs: tuple[str, ...] = CLASSIC_ENVS
    overrides: dict[str, Any] = field(default_factory=dict)
    reps: int = 2000  # rliable bootstrap replications
    grid: int = 40  # points of the curves against updates and seconds


CLASSIC_SCALES: dict[str, ClassicScale] = {
    "full": ClassicScale(tuple(range(10)), CALIBRATION_SEEDS[:3]),
    "quick": ClassicScale(
        (0, 1),
        CALIBRATION_SEEDS[:1],
        overrides={"max_env_steps": 4000, "hidden": (32, 32), "env.eval_every": 500},
        reps=200,
        grid=12,
    ),
}
