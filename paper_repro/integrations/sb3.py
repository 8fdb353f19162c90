"""Algorithm 1's lazy schedule for Stable-Baselines3's off-policy algorithms (an optional extra).

Two ways in, one implementation:

- ``LazyTrainFreq(threshold, c1=2, c2=6)``, a callback for SB3's ``DQN``, sb3-contrib's ``QRDQN``
  or RL Zoo's ``python -m rl_zoo3.train`` (its hyperparameter files take a ``callback:`` entry)::

      from stable_baselines3 import DQN
      from paper_repro.integrations.sb3 import LazyTrainFreq

      model = DQN("MlpPolicy", "CartPole-v1", learning_starts=1000, seed=0)
      model.learn(total_timesteps=10_000, callback=LazyTrainFreq(threshold=0.2))

- ``LazyDQN(policy, env, threshold, c1, c2, **dqn_kwargs)``, SB3's ``DQN`` whose ``learn()``
  always adds that callback and keeps a per-update log (``lazy_log``).

How Algorithm 1 maps onto SB3's loop (register A32, and A52 for the target period):

- **step** is ``model.num_timesteps``: env steps of the single env, equal to the transitions
  stored (SB3 stores each one before it may train). ``n_envs > 1`` is refused.
- **C3** is SB3's ``learning_starts``: SB3 trains only once ``num_timesteps > learning_starts``.
  (SB3 also acts uniformly at random for those first steps; ε-greedy starts after.)
- **C1, C2** drive SB3's own ``train_freq`` and ``gradient_steps``, which ``learn()`` re-reads at
  every rollout: after each gradient step the callback sets ``train_freq`` to
  ``TrainFreq(gap, "step")``, the env steps to the next step the rule picks given the new loss
  (the next multiple of N = C1 if loss > T else C2 after C3), and ``gradient_steps = 1``. So each
  training event is one gradient step on one mini-batch of ``batch_size``. A rollout that would
  run past ``learn()``'s budget is cut at the budget, with ``gradient_steps = 0``.
- **the loss** is the one the algorithm reports through SB3's public ``Logger.record`` under
  ``loss_key`` (``"train/loss"``: DQN's Huber loss, QR-DQN's quantile Huber loss) in the
  ``train()`` call of that gradient step. The callback taps ``record`` on the model's logger for
  the length of ``learn()`` (it forwards every call unchanged); it does not read the logger's
  stored values. Before the first gradient step the signal is ``inf`` (the C1 side, as in
  ``schedules.Lazy``); it changes only when the network is trained (register A26).
- **the target network** is copied every ``target_period`` *gradient steps* (register A52), not
  every ``target_update_interval`` env steps as SB3's DQN does: by default the period is
  translated from the model's own schedule, i.e. the gradient steps between two copies in SB3
  with the configured ``train_freq``, ``gradient_steps`` and ``target_update_interval``
  (``target_period_in_updates``; RL Zoo's CartPole-v1 128, Acrobot-v1 250, MountainCar-v0 300).
  ``target_update="keep"`` leaves SB3's env-step copy alone; an int sets the period.
- ``log``: ``train/lazy_mode`` (1 while the interval is C1, 0 while C2), ``train/lazy_interval``
  and ``train/n_updates``.

The schedule's state (the signal, the mode, the counters, the model's own ``train_freq``,
``gradient_steps`` and ``target_update_interval``) lives in ``model.lazy_state``, a plain dict that
``model.save`` stores and ``load`` restores. ``learn()`` ends with the model's own ``train_freq``,
``gradient_steps`` and ``target_update_interval`` put back. A checkpoint saved *during*
``learn()`` (e.g. by ``CheckpointCallback``) holds the callback's last ``train_freq`` and a
disabled env-step target copy: continue it with ``LazyTrainFreq`` (it resumes from
``lazy_state``), or call ``restore_schedule(model)`` to train it without the callback.

The rule itself is ``paper_repro.agent.schedules.Lazy``, called from Python, so this module and the
package's own trainer cannot drift apart.

SB3 is not a dependency of ``paper_repro``: install the extra with
``pip install 'paper_repro[sb3]'`` (sb3-contrib included; ``[zoo]`` adds rl-zoo3).
"""

from __future__ import annotations

import math
import warnings
from numbers import Integral, Real
from typing import Any

try:
    from stable_baselines3 import DQN
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, ConvertCallback
    from stable_baselines3.common.type_aliases import TrainFreq, TrainFrequencyUnit
    from stable_baselines3.common.utils import polyak_update
except ImportError as exc:  # one clear line instead of SB3's module path
    raise ImportError(
        "paper_repro.integrations.sb3 needs Stable-Baselines3: pip install 'paper_repro[sb3]' "
        "(or the 'bench' extra, which also carries stable-baselines3==2.9.2)"
    ) from exc

import gymnasium as gym

from paper_repro.agent.schedules import Lazy, Rate

__all__ = [
    "LazyDQN",
    "LazyTrainFreq",
    "RandomStarts",
    "RateTrainFreq",
    "maze_dqn",
    "next_rate_step",
    "next_update_step",
    "restore_schedule",
    "tap_record",
    "target_period_in_updates",
]

_OWN_LOOP_ARGS = ("train_freq", "gradient_steps")
# (online, target) network attributes whose copy SB3's DQN-family ``_on_step`` makes.
_TARGET_PAIRS = (("q_net", "q_net_target"), ("quantile_net", "quantile_net_target"))
# target_update_interval while the callback copies the target itself: SB3's DQN copies when
# ``_n_calls % target_update_interval == 0``, which never holds for a positive count below this.
_NEVER = 2**62


def _check_params(threshold: Any, c1: Any, c2: Any, who: str) -> None:
    if isinstance(threshold, bool) or not isinstance(threshold, Real):
        raise ValueError(f"{who} needs a numeric threshold=..., got {threshold!r}")
    if math.isnan(threshold):
        raise ValueError(f"{who} threshold must not be NaN")
    for name, value in (("c1", c1), ("c2", c2)):
        if isinstance(value, bool) or not isinstance(value, Integral) or value < 1:
            raise ValueError(f"{who} {name} must be an integer >= 1, got {value!r}")


def next_update_step(schedule: Lazy, step: int, signal: float) -> int:
    """The first env step after ``step`` at which Algorithm 1 trains, given the loss ``signal``
    (which cannot change before then: only training changes it): the smallest multiple of
    N = ``schedule.interval(signal)`` above both ``step`` and C3."""
    n = schedule.interval(signal)
    nxt = (max(int(step), schedule.learning_starts) // n + 1) * n
    assert schedule.should_train(nxt, signal), (step, signal, nxt)
    return nxt


def next_rate_step(schedule: Rate, step: int) -> int:
    """The first env step after ``step`` at which the fixed-rate control trains: the smallest
    learning-phase step k' = step' - C3 above ``step - C3`` at which floor(rate k') grows."""
    r, c3 = float(schedule.rate), int(schedule.learning_starts)
    k = max(int(step) - c3, 0)
    m = math.floor(k * r) + 1  # the update count to reach next
    nxt = max(k + 1, math.ceil(m / r))
    while math.floor(nxt * r) < m:  # float rounding of m / r
        nxt += 1
    while nxt - 1 > k and math.floor((nxt - 1) * r) >= m:
        nxt -= 1
    assert schedule.should_train(c3 + nxt), (step, r, c3 + nxt)
    return c3 + nxt


def tap_record(logger: Any, key: str, on_value: Any) -> Any:
    """Forward every ``logger.record`` call unchanged and call ``on_value(float(value))`` when
    ``key`` is recorded (SB3's public ``Logger.record`` is the seam; the logger's stored values
    are not read). Returns ``(untap, original_record)``: ``untap()`` puts the class's method back."""
    original = logger.record

    def record(k: str, value: Any, exclude: Any = None) -> None:
        original(k, value, exclude)
        if k == key:
            on_value(float(value))

    logger.record = record

    def untap() -> None:
        logger.__dict__.pop("record", None)  # back to the class's method

    return untap, original


def target_period_in_updates(train_freq: Any, gradient_steps: int, target_update_interval: int) -> int:
    """Gradient steps between two target copies in SB3's own DQN schedule.

    SB3 copies the target every ``target_update_interval`` env steps (in ``_on_step``, during the
    rollouts) and takes ``gradient_steps`` gradient steps (``-1``: as many as env steps) after
    every ``train_freq`` env steps. With an interval shorter than ``train_freq`` every burst sees a
    fresh copy and none inside it: the period is the burst, ``gradient_steps``. Otherwise it is the
    gradient steps made in ``target_update_interval`` env steps. RL Zoo's CartPole-v1 (256, 128,
    10) gives 128, Acrobot-v1 (4, -1, 250) 250, MountainCar-v0 (16, 8, 600) 300.
    """
    freq, unit = _as_train_freq(train_freq)
    if unit != TrainFrequencyUnit.STEP:
        raise ValueError(
            f"cannot translate a target period from train_freq={train_freq!r} in episodes; "
            "pass LazyTrainFreq(..., target_update=<gradient steps>)"
        )
    steps = freq if gradient_steps < 0 else int(gradient_steps)
    if steps == 0:
        raise ValueError("cannot translate a target period from gradient_steps=0")
    return max(1, round(max(int(target_update_interval), freq) * steps / freq))


def _as_train_freq(train_freq: Any) -> tuple[int, TrainFrequencyUnit]:
    """SB3's accepted spellings (int, (n, unit), TrainFreq, and the list a JSON round trip makes)."""
    if isinstance(train_freq, Integral):
        return int(train_freq), TrainFrequencyUnit.STEP
    freq, unit = train_freq
    return int(freq), TrainFrequencyUnit(unit)


def _target_pair(model: Any) -> tuple[Any, Any] | None:
    for online, target in _TARGET_PAIRS:
        if hasattr(model, online) and hasattr(model, target) and hasattr(model, "target_update_interval"):
            return getattr(model, online), getattr(model, target)
    return None


def restore_schedule(model: Any) -> None:
    """Put back the model's own ``train_freq``, ``gradient_steps`` and ``target_update_interval``
    (kept in ``model.lazy_state["base"]``), e.g. on a checkpoint saved during a lazy ``learn()``
    that is to be trained without the callback."""
    base = model.lazy_state["base"]
    freq, unit = _as_train_freq(base["train_freq"])
    model.train_freq = TrainFreq(freq, unit)
    model.gradient_steps = int(base["gradient_steps"])
    if base["target_update_interval"] is not None:
        model.target_update_interval = int(base["target_update_interval"])


class LazyTrainFreq(BaseCallback):
    """Algorithm 1's schedule for an SB3 off-policy algorithm (DQN, QR-DQN, ...).

    :param threshold: T, compared with the loss of the last gradient step (``loss_key``). Not in
        the paper in these units (register A32): calibrate it on your task, e.g. near the median
        loss of a pilot run.
    :param c1: train every ``c1`` env steps while the loss is above ``threshold`` (paper: 2)
    :param c2: train every ``c2`` env steps while it is at or below (paper: 6)
    :param target_update: the target network's period in gradient steps (register A52):
        ``"translate"`` (default) takes it from the model's own schedule
        (``target_period_in_updates``), an int sets it, ``"keep"`` leaves the algorithm's own
        target update as configured (SB3's DQN: every ``target_update_interval`` env steps).
    :param loss_key: the key under which the algorithm's ``train()`` records its loss
    :param keep_log: also append each gradient step's env step and loss to ``model.lazy_log``
    :param verbose: SB3's verbosity; 1 prints the translated target period
    """

    def __init__(
        self,
        threshold: float,
        c1: int = 2,
        c2: int = 6,
        target_update: str | int = "translate",
        loss_key: str = "train/loss",
        keep_log: bool = False,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose)
        _check_params(threshold, c1, c2, "LazyTrainFreq")
        if not (target_update in ("translate", "keep") or _positive_int(target_update)):
            raise ValueError(
                f"target_update must be 'translate', 'keep' or an integer >= 1, got {target_update!r}"
            )
        self.threshold, self.c1, self.c2 = float(threshold), int(c1), int(c2)
        self.target_update = target_update
        self.loss_key = loss_key
        self.keep_log = keep_log
        self._tap: tuple[Any, Any] | None = None  # (untap, the logger's record) while learn() runs
        self._total = 0
        self._awaiting_loss = False

    # -- the schedule ------------------------------------------------------------------------
    @property
    def schedule(self) -> Lazy:
        return Lazy(
            learning_starts=int(self.model.learning_starts), threshold=self.threshold, c1=self.c1, c2=self.c2
        )

    @property
    def state(self) -> dict[str, Any]:
        return self.model.lazy_state

    def _plan_next_rollout(self) -> None:
        """Set ``train_freq`` / ``gradient_steps`` so that the next rollout ends at the next step
        the rule picks, with one gradient step, or at the budget with none."""
        model, state = self.model, self.state
        now = int(model.num_timesteps)
        nxt = self._next_step(now, state["signal"])
        state["next_step"] = nxt
        if nxt <= self._total:
            model.train_freq, model.gradient_steps = TrainFreq(nxt - now, TrainFrequencyUnit.STEP), 1
        elif self._total > now:
            model.train_freq, model.gradient_steps = TrainFreq(self._total - now, TrainFrequencyUnit.STEP), 0
        self._awaiting_loss = False

    def _next_step(self, now: int, signal: float) -> int:
        return next_update_step(self.schedule, now, signal)

    def _record_schedule(self, record: Any, loss: float) -> None:
        record("train/lazy_mode", int(self.state["mode"] == "high"))
        record("train/lazy_interval", self.schedule.interval(loss))

    def _on_loss(self, loss: float) -> None:
        """Called by the tapped ``logger.record`` when ``train()`` reports ``loss_key``."""
        model, state = self.model, self.state
        if state["n_updates_at_train"] == int(model._n_updates):
            raise RuntimeError(f"{type(model).__name__}.train() recorded {self.loss_key!r} twice in one call")
        state["n_updates_at_train"] = int(model._n_updates)
        step = int(model.num_timesteps)
        if step != state["next_step"]:
            raise RuntimeError(f"a gradient step at env step {step}, the schedule said {state['next_step']}")
        state["signal"] = loss
        state["n_updates"] += 1
        state["mode"] = "high" if loss > self.threshold else "low"
        if self.keep_log:
            model.lazy_log["step"].append(step)
            model.lazy_log["loss"].append(loss)
        period = state["target_period"]
        if period is not None and state["n_updates"] % period == 0:
            online, target = _target_pair(model)  # type: ignore[misc]  # checked at training start
            polyak_update(online.parameters(), target.parameters(), model.tau)
            polyak_update(model.batch_norm_stats, model.batch_norm_stats_target, 1.0)
            state["target_copies"] += 1
        self._plan_next_rollout()
        record = self._tap[1]  # type: ignore[index]  # the untapped record: no recursion
        self._record_schedule(record, loss)
        record("train/n_updates", int(model._n_updates), exclude="tensorboard")

    # -- SB3 callback hooks ------------------------------------------------------------------
    def _on_training_start(self) -> None:
        model = self.model
        if getattr(model, "n_envs", 1) != 1:
            raise ValueError(f"LazyTrainFreq counts steps of a single env; got n_envs={model.n_envs}")
        if not hasattr(model, "train_freq") or not hasattr(model, "gradient_steps"):
            raise ValueError(f"LazyTrainFreq needs an off-policy algorithm; got {type(model).__name__}")
        self._total = int(self.locals["total_timesteps"])
        state = getattr(model, "lazy_state", None)
        if state is None:
            state = model.lazy_state = self._new_state()
        else:
            self._check_resumed(state)
        if self.keep_log and not hasattr(model, "lazy_log"):
            model.lazy_log = {"step": [], "loss": []}
        if state["target_period"] is not None:
            model.target_update_interval = _NEVER
        self._install_tap()
        self._plan_next_rollout()

    def _new_state(self) -> dict[str, Any]:
        model = self.model
        freq, unit = _as_train_freq(model.train_freq)
        base_target = getattr(model, "target_update_interval", None)
        base = {
            "train_freq": [freq, unit.value],
            "gradient_steps": int(model.gradient_steps),
            "target_update_interval": base_target,
        }
        if self.target_update == "keep":
            period = None
        else:
            if _target_pair(model) is None:
                raise ValueError(
                    f"LazyTrainFreq copies the target of DQN-family models only; for "
                    f"{type(model).__name__} pass target_update='keep'"
                )
            if self.target_update == "translate":
                period = target_period_in_updates(model.train_freq, model.gradient_steps, base_target)
            else:
                period = int(self.target_update)
        if self.verbose >= 1:
            print(f"LazyTrainFreq: target copied every {period} gradient steps (base {base})")
        return {
            "threshold": self.threshold,
            "c1": self.c1,
            "c2": self.c2,
            "signal": math.inf,
            "mode": "high",
            "n_updates": 0,
            "n_updates_at_train": -1,
            "next_step": None,
            "target_period": period,
            "target_copies": 0,
            "base": base,
        }

    def _check_resumed(self, state: dict[str, Any]) -> None:
        saved = (state["threshold"], state["c1"], state["c2"])
        if saved != (self.threshold, self.c1, self.c2):
            warnings.warn(
                f"LazyTrainFreq resumes a model trained with (threshold, c1, c2) = {saved}; "
                f"it now uses {(self.threshold, self.c1, self.c2)}",
                stacklevel=2,
            )
            state.update(threshold=self.threshold, c1=self.c1, c2=self.c2)
        if isinstance(self.target_update, int) and self.target_update != state["target_period"]:
            state["target_period"] = int(self.target_update)

    def _install_tap(self) -> None:
        if self._tap is not None:
            self._remove_tap()
        self._tap = tap_record(self.model.logger, self.loss_key, self._on_loss)

    def _remove_tap(self) -> None:
        if self._tap is not None:
            self._tap[0]()
            self._tap = None

    def _on_rollout_end(self) -> None:
        self._awaiting_loss = self.model.gradient_steps > 0

    def _on_rollout_start(self) -> None:
        self._check_loss_arrived()

    def _check_loss_arrived(self) -> None:
        if self._awaiting_loss:
            raise RuntimeError(
                f"{type(self.model).__name__}.train() did not record {self.loss_key!r} through "
                "logger.record; pass LazyTrainFreq(loss_key=...) with the key it records"
            )

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        try:
            if self.model.num_timesteps >= self._total:  # not cut short by another callback
                self._check_loss_arrived()
        finally:
            self._remove_tap()
            restore_schedule(self.model)


class RateTrainFreq(LazyTrainFreq):
    """A fixed-rate control for :class:`LazyTrainFreq`: ``rate`` gradient steps per env step after
    ``learning_starts``, spread evenly (``schedules.Rate``: one step whenever floor(rate k) grows at
    the k-th learning-phase step), whatever the loss. The target period and everything else are
    :class:`LazyTrainFreq`'s, so the two differ only in *when* they train (register A51).

    :param rate: gradient steps per env step, in (0, 1]
    """

    def __init__(self, rate: float, target_update: str | int = "translate", loss_key: str = "train/loss",
                 keep_log: bool = False, verbose: int = 0) -> None:  # fmt: skip
        if isinstance(rate, bool) or not isinstance(rate, Real) or not 0.0 < rate <= 1.0:
            raise ValueError(f"RateTrainFreq rate must be in (0, 1], got {rate!r}")
        super().__init__(math.inf, 1, 1, target_update, loss_key, keep_log, verbose)
        self.rate = float(rate)

    def _next_step(self, now: int, signal: float) -> int:
        return next_rate_step(Rate(rate=self.rate, learning_starts=int(self.model.learning_starts)), now)

    def _record_schedule(self, record: Any, loss: float) -> None:
        record("train/rate", self.rate)


def _positive_int(value: Any) -> bool:
    return isinstance(value, Integral) and not isinstance(value, bool) and value >= 1


class LazyDQN(DQN):
    """SB3's ``DQN`` trained on Algorithm 1's loss-threshold schedule (``LazyTrainFreq``).

    :param policy: as for ``DQN`` (``"MlpPolicy"``, ...)
    :param env: as for ``DQN``, but one env only (``n_envs == 1``)
    :param threshold: T, compared with the Huber TD loss of the last gradient step (SB3's
        ``train/loss``). Required; not in the paper in these units (register A32), so calibrate
        it on your task, e.g. a middle quantile of ``lazy_log["loss"]`` from a pilot run.
    :param c1: train every ``c1`` env steps while the loss signal is above ``threshold``
        (Algorithm 1's C1 = 2, paper Table I)
    :param c2: train every ``c2`` env steps while it is at or below (C2 = 6, paper Table I)
    :param kwargs: any other ``DQN`` argument; ``learning_starts`` plays Algorithm 1's C3 and
        ``target_update_interval`` counts *gradient steps* (register A52). ``train_freq`` and
        ``gradient_steps`` are not accepted: the schedule replaces them.

    ``lazy_log`` records each gradient step: ``lazy_log["step"][i]`` is the env step
    (``num_timesteps``) at which the i-th gradient step was taken and ``lazy_log["loss"][i]`` its
    loss, which became the signal; ``lazy_state`` (from the first ``learn()``) is the callback's
    whole state, the current signal in ``lazy_state["signal"]``. All persist across ``learn()``
    calls and through ``save`` / ``load``.
    """

    def __init__(
        self,
        policy: Any,
        env: Any,
        threshold: float | None = None,
        c1: int = 2,
        c2: int = 6,
        **kwargs: Any,
    ) -> None:
        passed = [name for name in _OWN_LOOP_ARGS if name in kwargs]
        if passed:
            raise ValueError(
                f"LazyDQN does not take {', '.join(passed)}: c1/c2 decide when to train, "
                "one gradient step each time"
            )
        # Set before DQN.__init__, which calls _setup_model (and so the check) at its end.
        # threshold defaults to None only so that SB3's load(), which builds the object without
        # arguments and then restores the saved ones, works; the check requires it.
        self.threshold = threshold
        self.c1 = c1
        self.c2 = c2
        self.lazy_log: dict[str, list[Any]] = {"step": [], "loss": []}
        # train_freq 1 / gradient_steps 1: "translate" then makes target_update_interval count
        # gradient steps (one per env step in that base schedule).
        super().__init__(policy, env, train_freq=(1, "step"), gradient_steps=1, **kwargs)

    def _setup_model(self) -> None:
        # Runs from __init__ and again from load() after the saved attributes are restored.
        _check_params(self.threshold, self.c1, self.c2, "LazyDQN")
        super()._setup_model()

    def _setup_learn(self, *args: Any, **kwargs: Any) -> Any:
        if self.n_envs != 1:
            raise ValueError(f"LazyDQN counts steps of a single env; got n_envs={self.n_envs}")
        return super()._setup_learn(*args, **kwargs)

    @property
    def schedule(self) -> Lazy:
        """The rule in force: ``schedules.Lazy`` with C3 = ``learning_starts``."""
        return Lazy(
            learning_starts=int(self.learning_starts),
            threshold=float(self.threshold),  # type: ignore[arg-type]  # checked in _setup_model
            c1=int(self.c1),
            c2=int(self.c2),
        )

    def learn(self, total_timesteps: int, callback: Any = None, **kwargs: Any) -> LazyDQN:
        lazy = LazyTrainFreq(self.threshold, self.c1, self.c2, keep_log=True)  # type: ignore[arg-type]
        if callback is None:
            callbacks: Any = lazy
        elif isinstance(callback, list):
            callbacks = CallbackList([lazy, *callback])
        elif isinstance(callback, BaseCallback):
            callbacks = CallbackList([lazy, callback])
        else:  # a plain function, as SB3 accepts
            callbacks = CallbackList([lazy, ConvertCallback(callback)])
        return super().learn(total_timesteps, callback=callbacks, **kwargs)


# -- SB3's DQN on the package's maze (the bench's baseline) --------------------------------------


class RandomStarts(gym.Wrapper):
    """Every reset starts on a random free cell (our exploring starts, A18) of the layout the env
    already has: SB3's reset seed is not passed on, so SB3 trains on our run's maze."""

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        return self.env.reset(options={"random_start": True})


def maze_dqn(seed: int = 0, learning_starts: int = 200) -> DQN:
    """SB3's DQN with the paper's hyperparameters on the package's 10×10 maze (through the Gymnasium
    API), the layout ``train()`` draws for ``seed``: the bench's baseline and the SB3 unit costs of
    ``cost_calibration``."""
    import torch

    from paper_repro.agent.trainer import seed_streams
    from paper_repro.env.maze import MazeEnv

    maze = MazeEnv(size=10, n_obstacles=9)
    maze.reset(seed=int(seed_streams(seed)["layout"].generate_state(1)[0]))  # train()'s layout
    env = RandomStarts(maze)
    return DQN(
        "MlpPolicy",
        env,
        learning_rate=0.01,
        gamma=0.9,
        batch_size=32,
        buffer_size=5000,
        learning_starts=learning_starts,
        target_update_interval=200,  # env steps; = 200 updates with train_freq 1, 1 gradient step
        train_freq=1,
        gradient_steps=1,
        exploration_initial_eps=0.1,
        exploration_final_eps=0.1,
        exploration_fraction=1.0,  # ε = 0.1
        policy_kwargs=dict(
            net_arch=[10, 10], optimizer_class=torch.optim.RMSprop, activation_fn=torch.nn.ReLU
        ),
        max_grad_norm=1e9,  # effectively no clipping
        device="cpu",
        seed=seed,
        verbose=0,
    )
