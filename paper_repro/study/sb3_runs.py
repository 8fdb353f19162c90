"""One run of the Stable-Baselines3 study (``experiments/beyond_sb3.py``): SB3's own ``DQN`` with
RL Zoo's tuned hyperparameters, on the zoo's schedule, on Algorithm 1's (``sb3.LazyTrainFreq``)
or at a fixed rate (``sb3.RateTrainFreq``), evaluated off the clock, with every count stored
beside every time. An optional extra: needs ``[sb3,zoo]`` (and ``gymnasium[box2d]`` for
LunarLander-v3).

- **Hyperparameters** are read at run time from the installed RL Zoo's own file,
  ``rl_zoo3/hyperparams/dqn.yml`` (:data:`ZOO_RELEASE`; :func:`zoo_hyperparams`), unchanged:
  ``n_timesteps`` is the budget, every other entry a ``DQN`` argument.
- **Arms** (:class:`~paper_repro.core.sb3_config.SB3Config`): ``zoo`` = that DQN as the zoo trains it; ``lazy`` = the same DQN
  with ``LazyTrainFreq(T, C1, C2)``, C1 = the zoo's env steps per gradient step
  (train_freq / gradient_steps, -1 = train_freq), C2 = 3 C1 (register A40), the target copied every
  P gradient steps translated from the zoo's schedule (A52); ``rate`` = the same DQN with
  ``RateTrainFreq(r)`` (A51) and the same target period.
- **Evaluation** (A42): every ``eval_every`` env steps and at the end of the budget, the greedy
  policy's mean return over ``eval_episodes`` episodes of a seeded evaluation env (the episodes run
  side by side, one batched forward pass per step), with the training clock paused.
- **Clock**: ``time.perf_counter`` over ``learn()`` minus the evaluations, in a process with one
  torch thread. Each evaluation point stores ``(env_steps, updates, train_s, return)``.
- **Loss signal**: ``train/loss`` through ``sb3.tap_record`` (the zoo arm: SB3's mean loss of each
  ``train()`` call; the lazy and rate arms: each gradient step's loss, their ``lazy_log``), and at
  every episode end the latest value (the per-episode signal T is calibrated from, A30).
- **Record**: a :class:`~paper_repro.store.result.RunResult` (config an ``SB3Config``), swept and
  stored as every run of the package is (``runner.run_sweep``, ``ResultStore``: checksums,
  quarantine, resume), keyed on :data:`SB3_ROOTS`' code version: ``counters`` the run's totals,
  ``episodes`` per episode its loss signal and the env step it ended at, ``final_state`` per
  evaluation :data:`EVAL_FIELDS`.
"""

from __future__ import annotations

import ast
import math
import time
from importlib import resources
from typing import Any

import numpy as np

from paper_repro.core.config import check_seed
from paper_repro.core.sb3_config import SB3_ARMS, SB3Config
from paper_repro.store.result import RunResult

__all__ = [
    "EVAL_FIELDS",
    "SB3_ROOTS",
    "ZOO_RELEASE",
    "intervals",
    "learning_phase_steps",
    "run",
    "sb3_code_version",
    "zoo_hyperparams",
]

#: The RL Zoo release whose ``hyperparams/dqn.yml`` the study reads (pyproject's ``zoo`` extra).
ZOO_RELEASE = "2.9.2"
ARMS = SB3_ARMS
#: The modules an SB3 run starts from: its stored runs are keyed on their code version
#: (``provenance.code_version(roots=SB3_ROOTS)``), so an edit of this study's run or of the SB3
#: integration recomputes them.
SB3_ROOTS: tuple[str, ...] = ("study.sb3_runs", "integrations.sb3")
#: The evaluation curve an SB3 run records in ``final_state``, one entry per evaluation: env steps,
#: gradient updates and training seconds at that moment, and the greedy mean return.
EVAL_FIELDS: tuple[str, ...] = ("eval_step", "eval_updates", "eval_train_s", "eval_return")


def sb3_code_version() -> str:
    """The code version the SB3 study's runs are stored under (:data:`SB3_ROOTS`)."""
    from paper_repro.store.provenance import code_version

    return code_version(roots=SB3_ROOTS)


def zoo_hyperparams(env_id: str) -> dict[str, Any]:
    """The installed RL Zoo's tuned DQN entry for ``env_id`` (``rl_zoo3/hyperparams/dqn.yml``), as
    ``DQN`` keyword arguments plus ``n_timesteps``; ``policy_kwargs`` parsed from its string."""
    from importlib.metadata import version

    import yaml

    got = version("rl_zoo3")
    if got != ZOO_RELEASE:
        raise ValueError(f"the study reads rl_zoo3 {ZOO_RELEASE}'s dqn.yml; installed is {got}")
    text = resources.files("rl_zoo3").joinpath("hyperparams/dqn.yml").read_text()
    table = yaml.safe_load(text)
    if env_id not in table:
        raise ValueError(f"rl_zoo3 {ZOO_RELEASE}'s dqn.yml has no entry for {env_id!r}")
    hp = dict(table[env_id])
    if "policy_kwargs" in hp:  # "dict(net_arch=[256, 256])": keywords of a dict(...) call, literals only
        call = ast.parse(hp["policy_kwargs"], mode="eval").body
        assert isinstance(call, ast.Call) and not call.args, hp["policy_kwargs"]
        hp["policy_kwargs"] = {k.arg: ast.literal_eval(k.value) for k in call.keywords}
    for key in ("n_timesteps", "buffer_size", "batch_size", "learning_starts", "train_freq",
                "gradient_steps", "target_update_interval"):  # fmt: skip
        if key in hp:
            hp[key] = int(hp[key])
    return hp


def intervals(hp: dict[str, Any]) -> tuple[int, int]:
    """(C1, C2) of the lazy arm (register A40): C1 = the zoo's env steps per gradient step, rounded,
    at least 1; C2 = 3 C1."""
    freq = int(hp["train_freq"])
    steps = freq if int(hp["gradient_steps"]) < 0 else int(hp["gradient_steps"])
    c1 = max(1, round(freq / steps))
    return c1, 3 * c1


def learning_phase_steps(r: RunResult) -> int:
    """Env steps of a run after ``learning_starts`` (no gradient step can come before)."""
    return max(0, int(r.counters["env_steps"]) - int(r.counters["learning_starts"]))


def _eval_seed(seed: int, k: int) -> int:
    return int(np.random.SeedSequence([seed, 1, k]).generate_state(1)[0])


class _Recorder:
    """The run's records: evaluations, per-episode loss signals, and the clock."""

    def __init__(self, spec: SB3Config, seed: int, model: Any) -> None:
        from stable_baselines3.common.env_util import make_vec_env

        self.spec, self.seed, self.model = spec, seed, model
        self.eval_env = make_vec_env(spec.env, n_envs=spec.eval_episodes)
        self.evals: dict[str, list[float]] = {"env_steps": [], "updates": [], "train_s": [], "return": []}
        self.episode_signal: list[float] = []
        self.episode_end_step: list[int] = []
        self.loss = math.nan
        self.t0 = self.paused = 0.0

    def evaluate(self) -> None:
        import torch

        t = time.perf_counter()
        env, n = self.eval_env, self.spec.eval_episodes
        env.seed(_eval_seed(self.seed, len(self.evals["return"])))
        obs = env.reset()
        total, done = np.zeros(n), np.zeros(n, dtype=bool)
        q_net = self.model.q_net if hasattr(self.model, "q_net") else None
        while not done.all():
            with torch.no_grad():
                if q_net is not None:
                    action = q_net(torch.as_tensor(obs, dtype=torch.float32)).argmax(dim=1).numpy()
                else:
                    action, _ = self.model.predict(obs, deterministic=True)
            obs, reward, dones, _ = env.step(action)
            total += np.where(done, 0.0, reward)
            done |= dones  # a VecEnv resets a finished env itself: its later rewards are not counted
        e = self.evals
        e["env_steps"].append(int(self.model.num_timesteps))
        e["updates"].append(int(self.model._n_updates))
        e["train_s"].append(t - self.t0 - self.paused)
        e["return"].append(float(total.mean()))
        self.paused += time.perf_counter() - t


def _callback(rec: _Recorder, eval_every: int, tap: bool) -> Any:
    """The clock and evaluation callback. ``tap``: read the loss through ``sb3.tap_record`` (the
    zoo arm); else from the schedule's per-gradient-step ``lazy_log`` (the lazy and rate arms)."""
    from stable_baselines3.common.callbacks import BaseCallback

    from paper_repro.integrations.sb3 import tap_record

    def on_loss(value: float) -> None:
        rec.loss = value

    class Clock(BaseCallback):
        untap: Any = None

        def _on_training_start(self) -> None:
            if tap:
                self.untap = tap_record(self.model.logger, "train/loss", on_loss)[0]
            rec.t0 = time.perf_counter()
            rec.evaluate()

        def _on_step(self) -> bool:
            log = getattr(self.model, "lazy_log", None)
            if not tap and log and log["loss"]:
                rec.loss = float(log["loss"][-1])
            for done in self.locals["dones"]:
                if done:
                    rec.episode_signal.append(rec.loss)
                    rec.episode_end_step.append(int(self.model.num_timesteps))
            if self.model.num_timesteps % eval_every == 0:
                rec.evaluate()
            return True

        def _on_training_end(self) -> None:
            if rec.evals["env_steps"][-1] != self.model.num_timesteps:
                rec.evaluate()
            if self.untap is not None:
                self.untap()

    return Clock()


def run(spec: SB3Config, seed: int) -> RunResult:
    """Train and evaluate one run (``runner.run_sweep``'s worker function for the SB3 study)."""
    import torch
    from stable_baselines3 import DQN
    from stable_baselines3.common.logger import Logger

    from paper_repro.integrations.sb3 import LazyTrainFreq, RateTrainFreq

    seed = check_seed(seed)
    torch.set_num_threads(1)
    hp = zoo_hyperparams(spec.env)
    budget = int(spec.n_timesteps or hp.pop("n_timesteps"))
    hp.pop("n_timesteps", None)
    if spec.net_arch is not None:
        hp["policy_kwargs"] = {**hp.get("policy_kwargs", {}), "net_arch": list(spec.net_arch)}
    policy = hp.pop("policy")
    model = DQN(policy, spec.env, seed=seed, device="cpu", verbose=0, **hp)
    # A logger that writes nothing, as verbose=0 does, set up front: left to learn(), SB3 makes an
    # empty folder /tmp/SB3-<time> for every run.
    model.set_logger(Logger(folder=None, output_formats=[]))
    rec = _Recorder(spec, seed, model)
    c1, c2 = intervals(hp)
    schedule: Any = None
    if spec.arm == "lazy":
        assert spec.threshold is not None
        schedule = LazyTrainFreq(spec.threshold, c1, c2, keep_log=True)
    elif spec.arm == "rate":
        assert spec.rate is not None
        schedule = RateTrainFreq(spec.rate, keep_log=True)
    callbacks = [_callback(rec, spec.eval_every, tap=schedule is None)] + ([schedule] if schedule else [])
    wall0 = time.perf_counter()
    model.learn(total_timesteps=budget, callback=callbacks)
    wall = time.perf_counter() - wall0
    rec.eval_env.close()
    state = getattr(model, "lazy_state", {})
    counters = {
        "budget": budget,
        "learning_starts": int(model.learning_starts),
        "c1": c1,
        "c2": c2,
        "target_period": state.get("target_period"),
        "env_steps": int(model.num_timesteps),
        "updates": int(model._n_updates),
        "train_s": rec.evals["train_s"][-1],
        "wall_s": wall,
        "eval_s": rec.paused,
        "torch_threads": torch.get_num_threads(),
    }
    episodes = {"signal": rec.episode_signal, "end_step": rec.episode_end_step}
    evals = dict(zip(EVAL_FIELDS, (rec.evals[k] for k in ("env_steps", "updates", "train_s", "return")), strict=True))
    return RunResult(spec, seed, counters, episodes, evals)  # type: ignore[arg-type]  # an SB3Config


