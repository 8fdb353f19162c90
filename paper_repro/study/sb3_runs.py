"""One run of the Stable-Baselines3 study (``experiments/beyond_sb3.py``): SB3's own ``DQN`` with
RL Zoo's tuned hyperparameters, on the zoo's schedule, on Algorithm 1's (``sb3.LazyTrainFreq``)
or at a fixed rate (``sb3.RateTrainFreq``), evaluated off the clock, with every count stored
beside every time. An optional extra: needs ``[sb3,zoo]`` (and ``gymnasium[box2d]`` for
LunarLander-v3).

- **Hyperparameters** are read at run time from the installed RL Zoo's own file,
  ``rl_zoo3/hyperparams/dqn.yml`` (:data:`ZOO_RELEASE`; :func:`zoo_hyperparams`), unchanged:
  ``n_timesteps`` is the budget, every other entry a ``DQN`` argument.
- **Arms** (:class:`SB3Run`): ``zoo`` = that DQN as the zoo trains it; ``lazy`` = the same DQN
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
"""

from __future__ import annotations

import ast
import concurrent.futures as cf
import hashlib
import json
import math
import multiprocessing
import os
import time
import traceback
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from paper_repro.core.config import check_seed

__all__ = [
    "ZOO_RELEASE",
    "SB3Run",
    "intervals",
    "learning_phase_steps",
    "run",
    "sweep",
    "zoo_hyperparams",
]

#: The RL Zoo release whose ``hyperparams/dqn.yml`` the study reads (pyproject's ``zoo`` extra).
ZOO_RELEASE = "2.9.2"
ARMS = ("zoo", "lazy", "rate")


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


def learning_phase_steps(record: dict[str, Any]) -> int:
    """Env steps of a run after ``learning_starts`` (no gradient step can come before)."""
    return max(0, int(record["env_steps"]) - int(record["learning_starts"]))


@dataclass(frozen=True)
class SB3Run:
    """One run: env, arm, seed, the arm's parameter (``threshold`` for lazy, ``rate`` for rate),
    and the scale's overrides of the zoo entry (``n_timesteps``, ``net_arch``) and evaluation."""

    env: str
    arm: str
    seed: int
    threshold: float | None = None
    rate: float | None = None
    n_timesteps: int | None = None
    net_arch: tuple[int, ...] | None = None
    eval_every: int = 1000
    eval_episodes: int = 10

    def __post_init__(self) -> None:
        object.__setattr__(self, "seed", check_seed(self.seed))  # a numpy integer becomes an int
        if self.arm not in ARMS:
            raise ValueError(f"arm must be one of {ARMS}, got {self.arm!r}")
        if (self.arm == "lazy") != (self.threshold is not None) or (self.arm == "rate") != (self.rate is not None):
            raise ValueError(f"{self.arm}: threshold is for lazy only (and required), rate for rate only")

    @property
    def label(self) -> str:
        extra = f" T={self.threshold:g}" if self.threshold is not None else f" r={self.rate:g}" if self.rate else ""
        return f"{self.env} {self.arm} seed={self.seed}{extra}"

    def key(self) -> str:
        """A file name for the stored record: the fields, hashed."""
        text = json.dumps(asdict(self), sort_keys=True)
        return f"{self.env}-{self.arm}-{self.seed}-{hashlib.sha256(text.encode()).hexdigest()[:12]}"


def _eval_seed(seed: int, k: int) -> int:
    return int(np.random.SeedSequence([seed, 1, k]).generate_state(1)[0])


class _Recorder:
    """The run's records: evaluations, per-episode loss signals, and the clock."""

    def __init__(self, spec: SB3Run, model: Any) -> None:
        from stable_baselines3.common.env_util import make_vec_env

        self.spec, self.model = spec, model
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
        env.seed(_eval_seed(self.spec.seed, len(self.evals["return"])))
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


def run(spec: SB3Run) -> dict[str, Any]:
    """Train and evaluate one run; its record (a JSON-ready dict)."""
    import torch
    from stable_baselines3 import DQN
    from stable_baselines3.common.logger import Logger

    from paper_repro.integrations.sb3 import LazyTrainFreq, RateTrainFreq

    torch.set_num_threads(1)
    hp = zoo_hyperparams(spec.env)
    budget = int(spec.n_timesteps or hp.pop("n_timesteps"))
    hp.pop("n_timesteps", None)
    if spec.net_arch is not None:
        hp["policy_kwargs"] = {**hp.get("policy_kwargs", {}), "net_arch": list(spec.net_arch)}
    policy = hp.pop("policy")
    model = DQN(policy, spec.env, seed=spec.seed, device="cpu", verbose=0, **hp)
    # A logger that writes nothing, as verbose=0 does, set up front: left to learn(), SB3 makes an
    # empty folder /tmp/SB3-<time> for every run.
    model.set_logger(Logger(folder=None, output_formats=[]))
    rec = _Recorder(spec, model)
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
    return {
        "spec": asdict(spec),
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
        "evals": rec.evals,
        "episode_signal": [None if math.isnan(x) else x for x in rec.episode_signal],
        "episode_end_step": rec.episode_end_step,
        "torch_threads": torch.get_num_threads(),
    }


def _init_worker() -> None:
    os.environ["OMP_NUM_THREADS"] = "1"  # before torch is imported in the worker
    os.environ["MKL_NUM_THREADS"] = "1"


def _run_or_traceback(spec: SB3Run) -> dict[str, Any] | str:
    try:
        return run(spec)
    except Exception:  # the sweep goes on; the failure is reported with its traceback
        return traceback.format_exc()


def sweep(
    specs: Sequence[SB3Run], store: Path, workers: int, desc: str = "SB3 runs", progress: bool = True
) -> tuple[dict[SB3Run, dict[str, Any]], dict[SB3Run, str]]:
    """``(records, failures)`` of ``specs``: a record stored under ``store`` (``<key>.json``) is
    loaded, the others run in the order given on ``workers`` forked processes (a process pool takes
    its tasks in submission order), each saved atomically as it arrives with its place in the sweep
    (``record["sweep"]``); ``workers = 0`` runs nothing (the stored records only)."""
    from tqdm.auto import tqdm

    from paper_repro.core.jsonsafe import json_safe
    from paper_repro.store.cache import write_atomic

    store.mkdir(parents=True, exist_ok=True)
    out: dict[SB3Run, dict[str, Any]] = {}
    failed: dict[SB3Run, str] = {}
    todo = []
    for s in specs:
        path = store / f"{s.key()}.json"
        if path.exists():
            out[s] = json.loads(path.read_text())
        else:
            todo.append(s)
    if not todo or workers == 0:
        return out, failed
    bar = tqdm(total=len(todo), desc=desc, disable=not progress)
    fork = multiprocessing.get_context("fork")
    with cf.ProcessPoolExecutor(workers, mp_context=fork, initializer=_init_worker) as pool:
        futures = {pool.submit(_run_or_traceback, s): (i, s) for i, s in enumerate(todo)}
        for f in cf.as_completed(futures):
            i, s = futures[f]
            got = f.result()
            bar.update(1)
            if isinstance(got, str):
                failed[s] = got
                continue
            got["sweep"] = {"desc": desc, "position": i, "of": len(todo), "workers": workers}
            write_atomic(store / f"{s.key()}.json", json.dumps(json_safe(got), allow_nan=False))
            out[s] = got
    bar.close()
    return out, failed
