"""Configuration: frozen dataclasses whose defaults are the paper's Table I.

Every field says where its value comes from: ``Table I``, a section of the paper, the RL Baselines3
Zoo's tuned DQN entry (``ZOO_SOURCE`` of :mod:`paper_repro.core.zoo`, for the Gymnasium tasks), or
``not in paper: ...`` with the id of its point in the ambiguity register, ``docs/ambiguities.md``
(A1-A20: the points of the paper's list of ambiguities; A21 onwards: found while writing the code),
and the reason for the choice.

A run is fully described by a config plus an integer seed (:func:`check_seed`): a maze run by a
:class:`TrainConfig` (``make_config``), a Gymnasium run by a :class:`GymConfig`
(``make_env_config``). Both are a :class:`DQNConfig`, the fields the two loops share; each adds only
the fields its own loop reads, so a field that does not apply cannot be set (:class:`ConfigError`).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import numbers
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

from paper_repro.core.zoo import ZOO_DQN

__all__ = [
    "MAX_MAZE_SIZE",
    "MAZE_PRESETS",
    "METHODS",
    "ConfigError",
    "DQNConfig",
    "EnvConfig",
    "GymConfig",
    "LazyConfig",
    "MazeConfig",
    "TrainConfig",
    "check_seed",
    "config_from_dict",
    "config_hash",
    "make_config",
    "make_env_config",
]


class ConfigError(ValueError):
    """A configuration value is invalid. The message is one line meant for the user."""


def _check(condition: bool, message: str) -> None:
    if not condition:
        raise ConfigError(message)


def _check_bools(obj: Any, *names: str) -> None:
    for name in names:
        v = getattr(obj, name)
        _check(isinstance(v, bool), f"{name} must be true or false, got {v!r}")


def _is_int(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _is_real(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def check_seed(seed: Any) -> int:
    """A run's seed, checked once for every entry point (the maze and Gymnasium trainers,
    ``runner.RunSpec``, ``sb3_runs.run``): an integer >= 0 (Python's or numpy's, not a bool),
    returned as a Python int. Every random stream of the run is derived from it."""
    _check(
        isinstance(seed, numbers.Integral) and not isinstance(seed, bool) and seed >= 0,
        f"seed must be an integer >= 0, got {seed!r}",
    )
    return int(seed)


#: not in paper: the largest maze side accepted (§4.1 uses 10, 15 and 20). A layout's move tables,
#: its BFS and the solved check (the greedy rollout over every cell at each episode end) grow with
#: size²: at 100 the layout is drawn in about 0.1 s and its tables take 0.6 MB, and an episode may
#: last 2 × 9,100 free cells = 18,200 steps, still inside the 300,000-step budget. Generating the
#: layout alone grows quadratically (about 1.7 s at 400), and 100000x100000 would allocate 10^10
#: cells, so larger specs are rejected before anything is allocated.
MAX_MAZE_SIZE: int = 100


@dataclass(frozen=True)
class MazeConfig:
    """The grid world of §4.1 (Fig 2)."""

    size: int = 10
    """Side of the square maze (§4.1: 10×10, 15×15, 20×20); 2 to :data:`MAX_MAZE_SIZE`."""
    n_obstacles: int = 9
    """Obstacle cells placed at random (§4.1: 9 / 27 / 52)."""
    reward_goal: float = 5.0
    """Table I: reward of goal."""
    reward_wall: float = -1.0
    """Table I: reward of wall (bumping into the gray border)."""
    reward_obstacle: float = -1.0
    """Table I: reward of obstacle."""
    reward_step: float = 0.0
    """not in paper (A48): any other move; 0 as in Morvan's maze code (Table I lists only the goal,
    wall and obstacle rewards)."""
    wall_terminal: bool = False
    """not in paper (A4): a bump into the wall leaves the agent in place and the episode goes on
    (a wall is the border, not a hazard; terminal walls end most random walks at once)."""
    obstacle_terminal: bool = True
    """not in paper (A5): an obstacle ends the episode, as Morvan's "hell" cells do."""
    max_steps_factor: float = 2.0
    """not in paper (A14): an episode is truncated after ``factor × free cells`` steps."""

    def __post_init__(self) -> None:
        _check(
            _is_int(self.size) and 2 <= self.size <= MAX_MAZE_SIZE,
            f"maze size must be an integer >= 2 and <= {MAX_MAZE_SIZE} (MAX_MAZE_SIZE), got {self.size!r}",
        )
        cells = self.size * self.size
        _check(
            _is_int(self.n_obstacles) and self.n_obstacles >= 0,
            f"obstacle count must be a non-negative integer, got {self.n_obstacles!r}",
        )
        # A path from one corner to the other visits at least 2*size-1 cells.
        max_solvable = cells - (2 * self.size - 1)
        _check(
            self.n_obstacles <= max_solvable,
            f"{self.n_obstacles} obstacles leave no path from start to goal in a "
            f"{self.size}x{self.size} maze: at most {max_solvable}",
        )
        for name in ("reward_goal", "reward_wall", "reward_obstacle", "reward_step"):
            v = getattr(self, name)
            _check(_is_real(v) and math.isfinite(v), f"{name} must be a finite number, got {v!r}")
        _check(
            _is_real(self.max_steps_factor)
            and math.isfinite(self.max_steps_factor)
            and self.max_steps_factor > 0,
            f"max_steps_factor must be a finite number > 0, got {self.max_steps_factor!r}",
        )
        _check_bools(self, "wall_terminal", "obstacle_terminal")

    @property
    def free_cells(self) -> int:
        return self.size * self.size - self.n_obstacles

    @property
    def max_episode_steps(self) -> int:
        return max(1, round(self.max_steps_factor * self.free_cells))


#: The paper's three mazes (§4.1).
MAZE_PRESETS: dict[str, tuple[int, int]] = {"10x10": (10, 9), "15x15": (15, 27), "20x20": (20, 52)}


@dataclass(frozen=True)
class LazyConfig:
    """Algorithm 1: the lazy training schedule."""

    threshold: float = 0.117
    """§4.2 / A2: T, in units of the ``td_loss`` signal. The paper's 2500 is on its own Q-sum
    scale. This default is the level the first full-scale run calibrated for the 10×10 maze
    (``experiments/fig4_threshold_calibration.py``); the experiments always calibrate T afresh from
    their own traditional runs, per maze and calibration draw (the committed full run's are its
    summary's ``thresholds``, ``expectations/full.json``)."""
    c1: int = 2
    """§4.2: train every C1 steps while the loss signal is above T (A1: high loss -> train more)."""
    c2: int = 6
    """§4.2: train every C2 steps while the loss signal is at or below T."""
    signal: Literal["td_loss", "net_diff"] = "td_loss"
    """not in paper (A2): the "loss = Q evaluate - Q target" compared with T. ``td_loss``: mean
    squared TD error of the latest mini-batch; ``net_diff``: mean |Q_eval - Q_target| over all free
    cells and actions, recomputed after each update."""
    reverse: bool = False
    """A1 ablation: the literal "C1 is bigger than C2" reading (high loss -> C2, the longer one)."""

    def __post_init__(self) -> None:
        _check(
            _is_real(self.threshold) and math.isfinite(self.threshold) and self.threshold >= 0,
            f"threshold must be a finite number >= 0, got {self.threshold!r}",
        )
        _check(_is_int(self.c1) and self.c1 >= 1, f"c1 must be an integer >= 1, got {self.c1!r}")
        _check(_is_int(self.c2) and self.c2 >= 1, f"c2 must be an integer >= 1, got {self.c2!r}")
        _check(self.signal in ("td_loss", "net_diff"), f"unknown lazy signal {self.signal!r}")
        _check_bools(self, "reverse")


@dataclass(frozen=True)
class EnvConfig:
    """A Gymnasium task with a ``Box`` observation and a ``Discrete`` action space (the classic-control
    study), and the parts of the zoo's DQN protocol the maze has no field for: :class:`GymConfig`'s
    ``env``. The zoo's other values land in the shared :class:`DQNConfig` fields (``make_env_config``,
    ``zoo.ZOO_DQN``). The defaults are the zoo's CartPole-v1 entry (``ZOO_SOURCE``, :mod:`.zoo`)."""

    id: str = "CartPole-v1"
    """Any registered Gymnasium id (the study's: CartPole-v1, Acrobot-v1, MountainCar-v0)."""
    reward_threshold: float | None = None
    """solved = mean greedy eval return >= this; None = ``gymnasium.spec(id).reward_threshold``
    (MountainCar-v0's spec carries the documented -110), A42."""
    train_freq: int = 256
    """ZOO_SOURCE ``train_freq``: the traditional (zoo) arm trains every this many env steps
    (CartPole-v1 256, Acrobot-v1 4, MountainCar-v0 16). The lazy arm ignores it (A40)."""
    gradient_steps: int = 128
    """ZOO_SOURCE ``gradient_steps``: gradient steps per training round of the zoo arm (CartPole-v1
    128, Acrobot-v1 -1 = as many as env steps collected, i.e. 4, MountainCar-v0 8)."""
    train_rate: float = 0.0
    """not in paper or zoo (A51): 0 = the ``train_freq`` / ``gradient_steps`` rounds; else the
    traditional arm makes this many gradient steps per env step (0 < rate <= 1), one at a time,
    spread evenly (``schedules.Rate``): the rate-matched control. The lazy arm ignores it."""
    target_update_interval: int = 10
    """ZOO_SOURCE ``target_update_interval``, in ENV STEPS as SB3 counts it (CartPole-v1 10,
    Acrobot-v1 250, MountainCar-v0 600); :attr:`TrainConfig.target_update` (in updates) is the
    maze's."""
    exploration_initial_eps: float = 1.0
    """SB3 DQN's default (the zoo does not set it): ε at step 0."""
    exploration_final_eps: float = 0.04
    """ZOO_SOURCE ``exploration_final_eps`` (CartPole-v1 0.04, Acrobot-v1 0.1, MountainCar-v0 0.07)."""
    exploration_fraction: float = 0.16
    """ZOO_SOURCE ``exploration_fraction``: ε falls linearly from the initial to the final value
    over this fraction of the budget (CartPole-v1 0.16, Acrobot-v1 0.12, MountainCar-v0 0.2)."""
    eval_every: int = 1000
    """not in paper or zoo (A42): evaluate the greedy policy every this many env steps (and at step
    0), off the training clock: the budget / 50 (CartPole-v1 1000, Acrobot-v1 2000, MountainCar-v0
    2400)."""
    eval_episodes: int = 10
    """not in paper: episodes per evaluation (the greedy policy's mean return), on its own seeded env."""

    def __post_init__(self) -> None:
        _check(isinstance(self.id, str) and bool(self.id), f"env id must be a non-empty string, got {self.id!r}")
        _check(
            self.reward_threshold is None
            or (_is_real(self.reward_threshold) and math.isfinite(self.reward_threshold)),
            f"reward_threshold must be a finite number or null, got {self.reward_threshold!r}",
        )
        for name in ("train_freq", "gradient_steps", "target_update_interval", "eval_every", "eval_episodes"):
            v = getattr(self, name)
            _check(_is_int(v) and v >= 1, f"env.{name} must be an integer >= 1, got {v!r}")
        _check(
            _is_real(self.train_rate) and 0 <= self.train_rate <= 1,
            f"env.train_rate must be in [0, 1], got {self.train_rate!r}",
        )
        for name in ("exploration_initial_eps", "exploration_final_eps", "exploration_fraction"):
            v = getattr(self, name)
            _check(_is_real(v) and 0 <= v <= 1, f"env.{name} must be in [0, 1], got {v!r}")

    def epsilon(self, step: int, budget: int) -> float:
        """SB3's linear schedule: ε after ``step`` of ``budget`` env steps."""
        end = self.exploration_fraction * budget
        frac = 1.0 if end <= 0 else min(1.0, step / end)
        return self.exploration_initial_eps + frac * (self.exploration_final_eps - self.exploration_initial_eps)


#: The four methods of the paper: traditional DQN, §3.1, §3.2 and §3.3.
METHODS: tuple[str, ...] = ("traditional", "lazy", "norep", "combined")
#: The methods on the lazy schedule (§3.1, §3.3) and those with the no-repetition rule (§3.2, §3.3).
LAZY_METHODS: tuple[str, ...] = ("lazy", "combined")
NOREP_METHODS: tuple[str, ...] = ("norep", "combined")



def _strict(cls: type) -> type:
    """Make the dataclass ``cls`` reject a keyword it has no field for with a :class:`ConfigError`
    that says where the field belongs (a maze field on a Gymnasium config, or the reverse)."""
    init = cls.__init__  # type: ignore[misc]
    names = frozenset(f.name for f in dataclasses.fields(cls))

    @functools.wraps(init)
    def __init__(self: Any, *args: Any, **kwargs: Any) -> None:
        for key in kwargs:
            if key not in names:
                raise ConfigError(_misplaced(cls, key))
        init(self, *args, **kwargs)

    cls.__init__ = __init__  # type: ignore[misc]
    return cls


def _misplaced(cls: type, key: str) -> str:
    """The error for config key ``key`` (dotted or not) that ``cls`` has no field for."""
    what = getattr(cls, "_WHAT", cls.__name__)
    for other in (TrainConfig, GymConfig):
        if other is not cls and (key in _field_names(other) or other._has(key)):
            return f"{key} does not apply to {what}: it is a field of {other._WHAT}"
    return f"unknown config key {key!r}"


#: The fields that are tuples in a config and lists in its JSON.
_TUPLES = ("hidden", "cost_weights")


@dataclass(frozen=True, kw_only=True)
class DQNConfig:
    """The fields of one DQN run that the maze (:class:`TrainConfig`) and a Gymnasium task
    (:class:`GymConfig`) share, each read by both loops. Defaults are Table I; ``make_env_config``
    sets the zoo's values on a Gymnasium task. Build one of the two subclasses, not this."""

    method: str = "traditional"
    """One of ``traditional``, ``lazy`` (§3.1), ``norep`` (§3.2), ``combined`` (§3.3); a Gymnasium
    task takes ``traditional`` or ``lazy`` (repetition removal needs the maze's transition model)."""
    lazy: LazyConfig = field(default_factory=LazyConfig)
    """Algorithm 1 (§3.1): the lazy schedule of the ``lazy`` and ``combined`` methods."""
    learning_rate: float = 0.01
    """Table I."""
    gamma: float = 0.9
    """Table I: discount factor."""
    batch_size: int = 32
    """Table I: mini-batch size."""
    memory_size: int = 5000
    """Table I: replay memory size."""
    learning_starts: int = 200
    """not in paper (A3): C3, train only after this many stored transitions (Morvan's 200)."""
    random_before_learning: bool = False
    """not in paper (A19): False keeps ε = 0.1 from step 0 (Table I); a Gymnasium task takes every
    action at random before ``learning_starts``, as SB3 does (``make_env_config``)."""
    hidden: tuple[int, ...] = (10, 10)
    """§4.1 / Fig 3 (A7): 2 -> 10 -> 10 -> 4, ReLU hidden layers."""
    optimizer: Literal["rmsprop", "adam", "sgd", "tf1_rmsprop"] = "rmsprop"
    """not in paper (A9, A45): ``rmsprop`` = torch's RMSprop (alpha 0.99, eps 1e-8 outside the square
    root, square average from zeros), which is NOT Morvan's; ``tf1_rmsprop`` = TF1's
    ``tf.train.RMSPropOptimizer`` defaults as Morvan's code uses them (decay 0.9, eps 1e-10 inside
    the square root, accumulator from ones, no momentum); ``adam`` / ``sgd`` in torch semantics."""
    init: Literal["morvan", "torch"] = "morvan"
    """not in paper (A9): weight initialisation. ``morvan`` = N(0, 0.3) weights, 0.1 biases, as in
    Morvan's maze code (and the traditional method solved more seeds with it than with ``torch`` =
    PyTorch's Linear default, see REPRODUCE.md's baseline notes)."""
    terminal_mask: bool = True
    """not in paper (A10): y = r at a terminal transition (Morvan does not mask)."""
    max_env_steps: int = 300_000
    """not in paper (A11): env-step budget, checked at every step; on the maze whichever budget ends
    first ends the run (300,000 steps: the budget of the outside prototype quoted in A18/A20); a
    Gymnasium run always runs it out (ZOO_SOURCE ``n_timesteps``)."""

    #: The nested configs: field name -> class (``replace``'s dotted keys, ``from_dict``).
    _NESTED: ClassVar[dict[str, type]] = {"lazy": LazyConfig}
    #: Fields ``to_dict`` leaves out at these values, so that every run stored before they existed
    #: keeps its key (``config_hash``).
    _OMITTED_AT_DEFAULT: ClassVar[dict[str, Any]] = {}
    #: What this config describes, for error messages.
    _WHAT: ClassVar[str] = "DQNConfig"

    def __post_init__(self) -> None:
        _check(
            type(self) is not DQNConfig,
            "DQNConfig is the shared base: build a TrainConfig (make_config) or a GymConfig (make_env_config)",
        )
        _check(isinstance(self.lazy, LazyConfig), "lazy must be a LazyConfig")
        _check(self.method in METHODS, f"unknown method {self.method!r}; choose one of {', '.join(METHODS)}")
        for name in ("batch_size", "memory_size", "max_env_steps"):
            v = getattr(self, name)
            _check(_is_int(v) and v >= 1, f"{name} must be an integer >= 1, got {v!r}")
        v = self.learning_starts
        _check(_is_int(v) and v >= 0, f"learning_starts must be an integer >= 0, got {v!r}")
        _check(self.batch_size <= self.memory_size, "batch_size must not exceed memory_size")
        _check(
            _is_real(self.learning_rate) and math.isfinite(self.learning_rate) and self.learning_rate > 0,
            f"learning_rate must be a finite number > 0, got {self.learning_rate!r}",
        )
        _check(_is_real(self.gamma) and 0 <= self.gamma < 1, f"gamma must be in [0, 1), got {self.gamma!r}")
        _check(
            isinstance(self.hidden, tuple)
            and len(self.hidden) >= 1
            and all(_is_int(h) and h >= 1 for h in self.hidden),
            f"hidden must be a non-empty tuple of positive integers, got {self.hidden!r}",
        )
        _check(
            self.optimizer in ("rmsprop", "adam", "sgd", "tf1_rmsprop"),
            f"unknown optimizer {self.optimizer!r}",
        )
        _check(self.init in ("morvan", "torch"), f"unknown init {self.init!r}")
        _check_bools(self, "terminal_mask", "random_before_learning")

    # -- method helpers -------------------------------------------------------------------
    @property
    def uses_lazy(self) -> bool:
        return self.method in LAZY_METHODS

    @property
    def uses_norep(self) -> bool:
        return self.method in NOREP_METHODS

    # -- (de)serialisation ----------------------------------------------------------------
    @classmethod
    def _has(cls, key: str) -> bool:
        """Whether ``key`` (``name`` or ``nested.name``) is a field of this config."""
        head, dot, leaf = key.partition(".")
        if not dot:
            return head in _field_names(cls) and head not in cls._NESTED
        return head in cls._NESTED and leaf in _field_names(cls._NESTED[head])

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        for name, default in self._OMITTED_AT_DEFAULT.items():
            if getattr(self, name) == default:
                del d[name]
        for name in _TUPLES:
            if name in d:
                d[name] = list(d[name])
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Any:
        """The config ``to_dict`` wrote. On :class:`DQNConfig` itself: a :class:`GymConfig` if the
        dict has an ``env``, else a :class:`TrainConfig` (:func:`config_from_dict`)."""
        if cls is DQNConfig:
            cls = GymConfig if "env" in d else TrainConfig
        d = dict(d)
        for key in d:
            if key not in _field_names(cls):
                raise ConfigError(_misplaced(cls, key))
        for name, kind in cls._NESTED.items():
            if name in d:
                sub = d[name]
                _check(isinstance(sub, dict), f"{name} must be an object, got {sub!r}")
                for key in sub:
                    if key not in _field_names(kind):
                        raise ConfigError(f"unknown config key {name}.{key!r}")
                d[name] = kind(**sub)
        for name in _TUPLES:
            if name in d:
                d[name] = tuple(d[name])
        return cls(**d)

    def replace(self, **overrides: Any) -> Any:
        """A copy with overrides; dotted keys reach nested configs: ``{"lazy.threshold": 0.1}``.

        Works on the dataclasses themselves (``dataclasses.replace``), so every override is
        validated by the constructors, as a config built by hand is. A key of the other kind of
        config (``epsilon`` on a Gymnasium task, ``env.*`` on the maze) is a :class:`ConfigError`."""
        top: dict[str, Any] = {}
        nested: dict[str, dict[str, Any]] = {name: {} for name in self._NESTED}
        for key, value in overrides.items():
            if not self._has(key):
                raise ConfigError(_misplaced(type(self), key))
            head, dot, leaf = key.partition(".")
            target, name = (nested[head], leaf) if dot else (top, key)
            target[name] = tuple(value) if name in _TUPLES and isinstance(value, list) else value
        for name, changes in nested.items():
            if changes:
                top[name] = dataclasses.replace(getattr(self, name), **changes)
        return dataclasses.replace(self, **top)


def _field_names(cls: type) -> frozenset[str]:
    return frozenset(f.name for f in dataclasses.fields(cls))


@_strict
@dataclass(frozen=True, kw_only=True)
class TrainConfig(DQNConfig):
    """One DQN training run on the maze: the shared fields (:class:`DQNConfig`) and the maze's own.
    Defaults are Table I; the rest is marked ``not in paper``."""

    maze: MazeConfig = field(default_factory=MazeConfig)
    """§4.1: the grid world."""
    train_every: int = 1
    """Training interval N for the fixed schedule (traditional DQN trains every step, §3.1;
    Fig 5 sweeps N = 1..10). Ignored by the lazy schedule."""
    train_rate: float | None = None
    """not in paper: the yoked control arm (A55). None = the method's own schedule; a float r in (0, 1] =
    ``schedules.Rate``: one update whenever floor(r k) grows, k stored transitions after C3, so
    floor(r k) updates by then (the replay ratio of another arm, e.g. lazy's, with the traditional
    or norep method). Not with the lazy methods, nor with ``train_every`` > 1. Hashed into the run
    key only when set (``to_dict`` leaves None out)."""
    epsilon: float = 0.1
    """Table I / §4.3 (A8): probability of a random action."""
    loss: Literal["mse", "morvan"] = "mse"
    """not in paper (A9, A45): ``mse`` = mean over the batch of (y - Q(s, a))^2; ``morvan`` = Morvan's
    mean over batch x actions of squared_difference(q_target, q_eval) with q_target = q_eval off
    the taken action, i.e. mse / 4 (so gradients / 4). The lazy td_loss signal is this loss."""
    target_update: int = 200
    """not in paper (A9): copy the evaluate net into the target net every this many updates
    (Morvan's replace_target_iter = 200), or env steps (``target_update_unit``)."""
    target_update_unit: Literal["updates", "env_steps"] = "updates"
    """not in paper (A46): ``updates`` = the copy counts gradient updates (Morvan's learn-step
    counter); ``env_steps`` = copy every ``target_update`` env steps after C3 (at steps C3 + k ·
    target_update), the same refresh rate in env steps for every schedule."""
    exploring_starts: bool = True
    """not in paper (A18): each training episode starts on a uniformly drawn free cell other than
    the goal; the solved check always starts from the fixed start corner."""
    norep_rule: Literal["back", "back_or_stay", "skip_store"] = "back"
    """not in paper (A13, A44): what the no-repetition rule does with a random action: ``back`` =
    redraw it if s_{t+1} == s_{t-1} (Algorithm 2, Fig 1; a look-ahead in the move table);
    ``back_or_stay`` also redraws a bump (s_{t+1} == s_t); ``skip_store`` = §3.2's "prevent the
    agent to store unnecessary correlated transitions": act, and if the random action took the
    agent straight back (s_{t+1} == s_{t-1}) do not store that transition (the step still
    happened: it counts, for the schedule too, and the agent moved)."""
    solved_k: int = 5
    """not in paper (A12): solved = the greedy rollout from the start reaches the goal in the
    BFS-shortest number of steps at this many consecutive episode ends."""
    check_every: int = 0
    """not in paper (A47): 0 = the solved check runs at every episode end; M > 0 = it runs every M
    env steps instead (a streak of ``solved_k`` consecutive checks is still solved, and a run that
    stops when solved stops mid-episode). With M > 0 there is no episode-end evaluation: an
    episode's path_length / qsum / net_diff record is the latest check's (-1 / NaN before one)."""
    max_episodes: int = 100_000
    """not in paper (A11): episode budget; a run that is not solved by then counts as unsolved."""
    stop_when_solved: bool = True
    """not in paper (A11): stop at the solved point ("training time until solved")."""
    min_episodes: int = 0
    """not in paper (A11): keep training at least this many episodes even when solved, so that
    the fixed-budget time (wall time at this episode) exists for every run that does not hit
    ``max_env_steps`` first; 0 disables."""
    record_policy_every: int = 0
    """not in paper: record the greedy policy every K episodes for the training animation; 0 = off."""
    record_signals: bool = False
    """not in paper (A24, A63): record the Fig 4/9 signals at every solved check (the per-episode
    ``qsum`` and ``net_diff``: every cell through both nets); False = the check walks the greedy path
    from the start alone, and the records have no ``qsum`` / ``net_diff``. The runs Fig 4, Fig 9 and
    the net_diff calibration read (the calibration seeds') set it. Hashed into the run key only when
    set (``to_dict`` leaves False out)."""
    stream: int = 0
    """not in paper: the A/A control (A72). 0 = the seed's own ε-greedy and replay streams; k > 0 = the
    k-th alternative pair, drawn from those streams' seed sequences; the layout stream (and with it the
    exploring starts) and the initial network's are kept. Hashed into the run key only when set
    (``to_dict`` leaves 0 out)."""
    max_cost: float = 0.0
    """not in paper: a compute budget; 0 = none. When > 0 the run also ends at the end of the step
    where env_steps w0 + updates w1 + greedy_forwards w2 + random_actions w3 >= max_cost (w =
    ``cost_weights``), as at ``max_env_steps``; the counters' ``stopped_by`` says which limit ended
    the run ("solved", "env_steps", "cost", "episodes") and ``cost`` is the final cost. Hashed into
    the run key only when set (``to_dict`` leaves the default out)."""
    cost_weights: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    """not in paper: the cost of one (env step, update, greedy forward pass, random action), for
    ``max_cost`` and the counters' ``cost``; non-negative and finite. Hashed into the run key only
    when not all zero."""

    _NESTED: ClassVar[dict[str, type]] = {"maze": MazeConfig, "lazy": LazyConfig}
    _OMITTED_AT_DEFAULT: ClassVar[dict[str, Any]] = {
        "train_rate": None,
        "record_signals": False,
        "stream": 0,
        "max_cost": 0.0,
        "cost_weights": (0.0, 0.0, 0.0, 0.0),
    }
    _WHAT: ClassVar[str] = "the maze (TrainConfig, make_config)"

    def __post_init__(self) -> None:
        _check(isinstance(self.maze, MazeConfig), "maze must be a MazeConfig")
        super().__post_init__()
        for name in ("train_every", "target_update", "solved_k", "max_episodes"):
            v = getattr(self, name)
            _check(_is_int(v) and v >= 1, f"{name} must be an integer >= 1, got {v!r}")
        for name in ("min_episodes", "record_policy_every", "check_every", "stream"):
            v = getattr(self, name)
            _check(_is_int(v) and v >= 0, f"{name} must be an integer >= 0, got {v!r}")
        _check(
            _is_real(self.epsilon) and 0 <= self.epsilon <= 1,
            f"epsilon must be in [0, 1], got {self.epsilon!r}",
        )
        _check(self.loss in ("mse", "morvan"), f"unknown loss {self.loss!r}")
        _check(
            self.target_update_unit in ("updates", "env_steps"),
            f"unknown target_update_unit {self.target_update_unit!r}",
        )
        _check(
            self.norep_rule in ("back", "back_or_stay", "skip_store"),
            f"unknown norep_rule {self.norep_rule!r}",
        )
        _check_bools(self, "stop_when_solved", "exploring_starts", "record_signals")
        r = self.train_rate
        _check(
            r is None or (_is_real(r) and 0 < r <= 1),
            f"train_rate must be None or a number in (0, 1], got {r!r}",
        )
        _check(r is None or not self.uses_lazy, f"train_rate replaces the schedule: not with method {self.method!r}")
        _check(r is None or self.train_every == 1, "train_rate and train_every > 1 are two schedules: set one")
        w = self.cost_weights
        _check(
            isinstance(w, tuple) and len(w) == 4 and all(_is_real(x) and math.isfinite(x) and x >= 0 for x in w),
            f"cost_weights must be a tuple of 4 non-negative finite numbers, got {w!r}",
        )
        m = self.max_cost
        _check(
            _is_real(m) and math.isfinite(m) and m >= 0,
            f"max_cost must be a non-negative finite number, got {m!r}",
        )
        _check(m == 0 or any(x > 0 for x in w), "max_cost > 0 needs a positive cost weight (cost_weights)")


@_strict
@dataclass(frozen=True, kw_only=True)
class GymConfig(DQNConfig):
    """One DQN training run on a Gymnasium task (the classic-control study,
    ``paper_repro.agent.gym_trainer``): the shared fields (:class:`DQNConfig`) and the task with
    the zoo's protocol (:class:`EnvConfig`). ``make_env_config`` builds it with the zoo's values.
    The run always lasts ``max_env_steps`` (the zoo's fixed budget) and is evaluated every
    ``env.eval_every`` env steps; the maze's episode budget, solved check, ε, target period in
    updates and repetition rules are not its fields."""

    env: EnvConfig = field(default_factory=EnvConfig)
    """not in paper: the Gymnasium task and the zoo's schedule, exploration and evaluation."""

    _NESTED: ClassVar[dict[str, type]] = {"env": EnvConfig, "lazy": LazyConfig}
    _WHAT: ClassVar[str] = "a Gymnasium task (GymConfig, make_env_config)"

    def __post_init__(self) -> None:
        _check(isinstance(self.env, EnvConfig), "env must be an EnvConfig")
        _check(
            not self.uses_norep,
            f"method {self.method!r} needs a transition model (repetition removal, §3.2): "
            f"it applies to the maze only, not to {self.env.id}; use traditional or lazy",
        )
        super().__post_init__()
        _check(
            self.lazy.signal == "td_loss",
            "the net_diff signal needs the maze's free cells; use lazy.signal=td_loss on a gym env",
        )


def config_from_dict(d: dict[str, Any]) -> TrainConfig | GymConfig:
    """The config a stored run's ``config`` dict describes: a :class:`GymConfig` if it has an
    ``env``, else a :class:`TrainConfig`."""
    return DQNConfig.from_dict(d)  # type: ignore[no-any-return]


def make_config(maze: str = "10x10", method: str = "traditional", **overrides: Any) -> TrainConfig:
    """The configuration of one of the paper's mazes (``10x10``, ``15x15``, ``20x20``) or any
    ``NxN[:K]`` maze (K obstacles; default density of the 10×10 preset), for a method."""
    size, n_obstacles = parse_maze(maze)
    base = TrainConfig(maze=MazeConfig(size=size, n_obstacles=n_obstacles), method=method)
    return base.replace(**overrides) if overrides else base


def make_env_config(env_id: str, method: str = "traditional", **overrides: Any) -> GymConfig:
    """The configuration of Gymnasium task ``env_id`` for ``traditional`` (the zoo's own schedule)
    or ``lazy``: the zoo's tuned DQN values (``zoo.ZOO_DQN``) where it has an entry, its CartPole
    values otherwise, Adam and PyTorch's init as SB3's DQN, random actions before learning starts
    (SB3)."""
    base = GymConfig(
        env=EnvConfig(id=env_id),
        method=method,
        hidden=(256, 256),
        optimizer="adam",
        init="torch",
        random_before_learning=True,
    )
    zoo = ZOO_DQN.get(env_id, ZOO_DQN["CartPole-v1"])
    return base.replace(**{**zoo, **overrides})


def parse_maze(spec: str) -> tuple[int, int]:
    """``"15x15"`` -> (15, 27); ``"8x8:5"`` -> (8, 5)."""
    if spec in MAZE_PRESETS:
        return MAZE_PRESETS[spec]
    head, _, obs = spec.partition(":")
    a, sep, b = head.partition("x")
    if not sep or not a.isdigit() or not b.isdigit() or a != b or (obs and not obs.isdigit()):
        raise ConfigError(f"unknown maze {spec!r}; use one of {', '.join(MAZE_PRESETS)} or NxN[:OBSTACLES]")
    # Bound the side (and the obstacle count) on the digits, before any arithmetic on them.
    if len(a.lstrip("0")) > len(str(MAX_MAZE_SIZE)) or int(a) > MAX_MAZE_SIZE:
        raise ConfigError(
            f"maze {spec!r} is too large: the side must be at most {MAX_MAZE_SIZE} (MAX_MAZE_SIZE)"
        )
    size = int(a)
    if len(obs.lstrip("0")) > len(str(size * size)):
        raise ConfigError(f"maze {spec!r} has more obstacles than its {size * size} cells")
    n_obstacles = int(obs) if obs else round(0.09 * size * size)
    MazeConfig(size=size, n_obstacles=n_obstacles)  # validate
    return size, n_obstacles


def config_hash(config: DQNConfig, seed: int, code_version: str = "") -> str:
    """A stable key for (config, seed, code version): the result cache's file name."""
    payload = json.dumps({"config": config.to_dict(), "seed": seed, "code": code_version}, sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()[:20]
