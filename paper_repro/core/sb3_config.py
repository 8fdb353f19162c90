"""The configuration of one run of the Stable-Baselines3 study (``paper_repro.study.sb3_runs``):
SB3's own ``DQN`` with RL Zoo's tuned hyperparameters, on one of the study's three schedules
(register A59). A frozen dataclass validated when built, stored in a run's ``config`` under the
key ``sb3`` (:meth:`SB3Config.to_dict`), so the one run store keeps it beside the maze's and the
Gymnasium task's configs (``store.cache``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from paper_repro.core.config import ConfigError

__all__ = ["SB3_ARMS", "SB3Config"]

#: The SB3 study's arms: the zoo's own schedule, Algorithm 1's (``LazyTrainFreq``) and a fixed rate
#: (``RateTrainFreq``, A51).
SB3_ARMS: tuple[str, ...] = ("zoo", "lazy", "rate")


@dataclass(frozen=True)
class SB3Config:
    """One SB3 run but its seed: env, arm, the arm's parameter (``threshold`` for lazy, A60;
    ``rate`` for rate, A60) and the scale's overrides of the zoo entry (``n_timesteps``,
    ``net_arch``) and of the evaluation (A42)."""

    env: str
    """a Gymnasium id with an entry in RL Zoo's ``hyperparams/dqn.yml`` (A59)."""
    arm: str
    """one of :data:`SB3_ARMS`."""
    threshold: float | None = None
    """the lazy arm's T, calibrated on the zoo arm's calibration runs (A60)."""
    rate: float | None = None
    """the rate arm's updates per env step, the lazy arm's realised rate (A60)."""
    n_timesteps: int | None = None
    """the budget; None: the zoo's ``n_timesteps`` (A61)."""
    net_arch: tuple[int, ...] | None = None
    """hidden layers; None: the zoo's ``policy_kwargs`` (the quick scale shrinks them)."""
    eval_every: int = 1000
    """env steps between two evaluations of the greedy policy, off the clock (A42)."""
    eval_episodes: int = 10
    """episodes per evaluation (A42)."""

    def __post_init__(self) -> None:
        if self.arm not in SB3_ARMS:
            raise ConfigError(f"arm must be one of {SB3_ARMS}, got {self.arm!r}")
        if (self.arm == "lazy") != (self.threshold is not None) or (self.arm == "rate") != (self.rate is not None):
            raise ConfigError(f"{self.arm}: threshold is for lazy only (and required), rate for rate only")
        if self.net_arch is not None:
            object.__setattr__(self, "net_arch", tuple(int(n) for n in self.net_arch))
        for name in ("eval_every", "eval_episodes"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ConfigError(f"{name} must be an integer >= 1, got {value!r}")

    def label(self, seed: int) -> str:
        """The run's name in progress and error lines."""
        extra = f" T={self.threshold:g}" if self.threshold is not None else f" r={self.rate:g}" if self.rate else ""
        return f"{self.env} {self.arm} seed={seed}{extra}"

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        if d["net_arch"] is not None:
            d["net_arch"] = list(d["net_arch"])
        return {"sb3": d}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SB3Config:
        """The config :meth:`to_dict` wrote."""
        if set(d) != {"sb3"} or not isinstance(d["sb3"], dict):
            raise ConfigError("an SB3 run's config is {'sb3': {...}}")
        return cls(**d["sb3"])
