"""Algorithm 1's lazy schedule as a drop-in for Stable-Baselines3's DQN (an optional extra).

``LazyDQN`` is SB3's ``DQN`` with one change: *when* it takes a gradient step. After C3 stored
transitions it trains every C1 env steps while the loss signal is above ``threshold`` and every
C2 env steps while it is at or below (register A1: high loss → train more often). Everything else
(network, replay buffer, ε schedule, target updates, saving, callbacks, logging) is SB3's own::

    from paper_repro.sb3 import LazyDQN

    model = LazyDQN("MlpPolicy", "CartPole-v1", threshold=0.05, c1=2, c2=6, learning_starts=1000, seed=0)
    model.learn(total_timesteps=10_000)
    model.lazy_log["step"], model.lazy_log["loss"]  # one entry per gradient step

How Algorithm 1 maps onto SB3's loop (register A32):

- **step** is ``model.num_timesteps``: env steps of the single env, which equals the number of
  transitions stored so far (SB3 stores every transition before it may train). Only one env is
  supported; a vectorised env with ``n_envs > 1`` is refused.
- **C3** is SB3's ``learning_starts``: SB3 calls ``train()`` only once
  ``num_timesteps > learning_starts``, which is Algorithm 1's ``step > C3``. (SB3 also acts
  uniformly at random during those first ``learning_starts`` steps; ε-greedy starts after.)
- **C1, C2** replace ``train_freq``: LazyDQN runs SB3's loop with ``train_freq=1`` and
  ``gradient_steps=1`` and skips the steps that the schedule does not pick, so every training
  event is exactly one gradient step on one mini-batch of ``batch_size``. Passing
  ``train_freq`` or ``gradient_steps`` is an error.
- **the loss signal** is the TD loss SB3 computes in ``DQN.train()`` — its Huber loss
  (``smooth_l1_loss``) of the last gradient step, the value SB3 logs as ``train/loss`` — so
  ``threshold`` is in those units. Before the first gradient step there is no loss yet; the signal
  is ``inf`` (the high-loss side, interval C1), as in ``schedules.Lazy``. The signal is refreshed
  only when the network is trained (register A26).
- ``target_update_interval`` and the ε schedule still count env steps, as in plain DQN.

The rule itself is ``paper_repro.schedules.Lazy.should_train``, called from Python, so this
module and the package's own trainer cannot drift apart.

SB3 is not a dependency of ``paper_repro``: install the extra with
``pip install 'paper_repro[sb3]'`` (the ``bench`` extra also carries it).
"""

from __future__ import annotations

import math
from numbers import Integral, Real
from typing import Any

try:
    from stable_baselines3 import DQN
except ImportError as exc:  # one clear line instead of SB3's module path
    raise ImportError(
        "paper_repro.sb3 needs Stable-Baselines3: pip install 'paper_repro[sb3]' "
        "(or the 'bench' extra, which also carries stable-baselines3==2.9.2)"
    ) from exc

from paper_repro.schedules import Lazy

__all__ = ["LazyDQN"]

_OWN_LOOP_ARGS = ("train_freq", "gradient_steps")


class LazyDQN(DQN):
    """SB3's ``DQN`` trained on Algorithm 1's loss-threshold schedule.

    :param policy: as for ``DQN`` (``"MlpPolicy"``, ...)
    :param env: as for ``DQN``, but one env only (``n_envs == 1``)
    :param threshold: T, compared with the Huber TD loss of the last gradient step (SB3's
        ``train/loss``). Required; not in the paper in these units (register A32), so calibrate
        it on your task, e.g. a middle quantile of ``lazy_log["loss"]`` from a pilot run.
    :param c1: train every ``c1`` env steps while the loss signal is above ``threshold``
        (Algorithm 1's C1 = 2, paper Table I)
    :param c2: train every ``c2`` env steps while it is at or below (C2 = 6, paper Table I)
    :param kwargs: any other ``DQN`` argument; ``learning_starts`` plays Algorithm 1's C3.
        ``train_freq`` and ``gradient_steps`` are not accepted: the schedule replaces them.

    ``lazy_log`` records each gradient step: ``lazy_log["step"][i]`` is the env step
    (``num_timesteps``) at which the i-th gradient step was taken and ``lazy_log["loss"][i]`` its
    Huber loss, which became the signal. ``lazy_signal`` is the current signal. Both persist
    across ``learn()`` calls and through ``save`` / ``load``.

    ``train()`` is the schedule's gate: SB3's ``learn()`` calls it after every env step past
    ``learning_starts``, and it takes one gradient step only on the steps the rule picks. To
    force an update outside the schedule, call ``DQN.train(model, gradient_steps, batch_size)``.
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
        # Set before DQN.__init__, which calls _setup_model (and so _check_schedule) at its end.
        # threshold defaults to None only so that SB3's load(), which builds the object without
        # arguments and then restores the saved ones, works; _check_schedule requires it.
        self.threshold = threshold
        self.c1 = c1
        self.c2 = c2
        self.lazy_signal = math.inf
        self.lazy_log: dict[str, list[Any]] = {"step": [], "loss": []}
        super().__init__(policy, env, train_freq=(1, "step"), gradient_steps=1, **kwargs)

    def _check_schedule(self) -> None:
        if isinstance(self.threshold, bool) or not isinstance(self.threshold, Real):
            raise ValueError(f"LazyDQN needs a numeric threshold=..., got {self.threshold!r}")
        if math.isnan(self.threshold):
            raise ValueError("LazyDQN threshold must not be NaN")
        for name in ("c1", "c2"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, Integral) or value < 1:
                raise ValueError(f"LazyDQN {name} must be an integer >= 1, got {value!r}")

    def _setup_model(self) -> None:
        # Runs from __init__ and again from load() after the saved attributes are restored.
        self._check_schedule()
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
            threshold=float(self.threshold),  # type: ignore[arg-type]  # checked by _check_schedule
            c1=int(self.c1),
            c2=int(self.c2),
        )

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        """One gradient step if Algorithm 1 picks this env step, else nothing.

        ``gradient_steps`` is SB3's (always 1 here, since ``train_freq=1``) and is not used: a
        training event is one gradient step.
        """
        step = self.num_timesteps
        if not self.schedule.should_train(step, self.lazy_signal):
            return
        super().train(gradient_steps=1, batch_size=batch_size)
        # DQN.train records the mean Huber loss of its gradient steps; with one step it is that
        # step's loss. Read it back instead of recomputing the TD loss.
        loss = float(self.logger.name_to_value["train/loss"])
        self.lazy_signal = loss
        self.lazy_log["step"].append(step)
        self.lazy_log["loss"].append(loss)
