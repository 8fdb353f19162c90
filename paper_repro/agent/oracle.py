"""The reference learner: Algorithm 1 in readable numpy, and the test oracle of the compiled one.

Read this module to see what a run computes, step by step, and extend an idea here first: a change
to the schedule, the exploration or the update is a few lines of Python below; the compiled trainer
(``paper_repro.agent.trainer``) must then compute the same bits, which ``tests/test_trainer.py`` and
``experiments/trainer_equivalence.py`` check by running both and comparing the runs. It is the trainer as it was written in
numpy before the compiled kernels (numpy views over torch parameters, hand-written
back-propagation, the replay memory, explorers and schedules as Python classes). Its matrix
products are the kernel's fixed-order chains in elementwise numpy (:func:`chain_matmul`,
:func:`chain_sum`), never BLAS, so the two agree bit for bit on every CPU.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import torch
from torch import nn

from paper_repro.agent.qnet import build_mlp
from paper_repro.agent.trainer import seed_streams
from paper_repro.core.config import TrainConfig
from paper_repro.env.maze import Layout, MazeEnv
from paper_repro.store.result import EPISODE_FIELDS, SIGNAL_FIELDS, RunResult

# ---------------------------------------------------------------------- schedules


@dataclass
class EveryN:
    """Train every ``n`` steps once ``step > learning_starts`` (the traditional method is n = 1)."""

    n: int = 1
    learning_starts: int = 0

    def interval(self, signal: float) -> int:
        return self.n

    def should_train(self, step: int, signal: float = math.inf) -> bool:
        return step > self.learning_starts and step % self.interval(signal) == 0


@dataclass
class Lazy:
    """Algorithm 1: N = C1 while ``signal > threshold``, else C2; train when step % N == 0.

    ``reverse=True`` swaps the two sides (A1's literal "C1 is bigger than C2" reading). A signal
    that does not exist yet (no update so far) is ``inf``: the high-loss side.
    """

    learning_starts: int = 0
    threshold: float = 0.0
    c1: int = 2
    c2: int = 6
    reverse: bool = False

    def interval(self, signal: float) -> int:
        high = signal > self.threshold
        if self.reverse:
            high = not high
        return self.c1 if high else self.c2

    should_train = EveryN.should_train


# ---------------------------------------------------------------------- explorers


class RandomActionPolicy:
    """Uniform random exploratory action (the traditional method)."""

    rejected = 0  # resamples rejected so far (always 0 here)

    def draw(self, rng: np.random.Generator, cell: int, prev_cell: int) -> int:
        return int(rng.integers(4))


class NoRepetition(RandomActionPolicy):
    """Resample a random action that leads straight back (``back``), or also one that bumps and
    stays put (``back_or_stay``), A13. ``next_cell[cell, a]`` is the maze's move table with the
    agent's own cell for a wall bump."""

    def __init__(self, next_cell: np.ndarray, rule: str = "back") -> None:
        if rule not in ("back", "back_or_stay"):
            raise ValueError(f"unknown rule {rule!r}")
        self.next_cell = next_cell
        self.also_stay = rule == "back_or_stay"
        self.rejected = 0
        self.dead_ends = 0

    def forbidden(self, cell: int, prev_cell: int, a: int) -> bool:
        nxt = self.next_cell[cell, a]
        return (prev_cell >= 0 and nxt == prev_cell) or (self.also_stay and nxt == cell)

    def draw(self, rng: np.random.Generator, cell: int, prev_cell: int) -> int:
        a = int(rng.integers(4))
        if not self.forbidden(cell, prev_cell, a):
            return a
        if all(self.forbidden(cell, prev_cell, b) for b in range(4)):
            self.dead_ends += 1
            return a  # dead end: nothing else is allowed, keep the draw
        while self.forbidden(cell, prev_cell, a):
            self.rejected += 1
            a = int(rng.integers(4))
        return a


# ---------------------------------------------------------------------- replay memory


class ReplaySamples(NamedTuple):
    """A mini-batch, as SB3's ``ReplayBufferSamples``."""

    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_obs: np.ndarray
    terminated: np.ndarray


class ReplayMemory:
    """Fixed-capacity FIFO memory (Table I: 5000). The oldest transition is overwritten first.

    Only ``terminated`` is stored as the done flag (A14): a truncated episode still bootstraps.
    """

    def __init__(self, capacity: int, obs_dim: int = 2) -> None:
        if capacity < 1:
            raise ValueError("capacity must be >= 1")
        self.capacity = capacity
        # One row per transition, [obs | next_obs | reward | terminated], so that a mini-batch of
        # the float fields is one gather (``gather``); the named fields are views of its columns.
        self._table = np.zeros((capacity, 2 * obs_dim + 2), dtype=np.float64)
        self.obs = self._table[:, :obs_dim]
        self.next_obs = self._table[:, obs_dim : 2 * obs_dim]
        self.rewards = self._table[:, 2 * obs_dim]
        self.terminated = self._table[:, 2 * obs_dim + 1]
        self.actions = np.zeros(capacity, dtype=np.int64)
        self._batch: dict[int, tuple[np.ndarray, ReplaySamples]] = {}  # gather's buffers, by batch size
        self.pos = 0  # where the next transition goes
        self.size = 0  # how many are stored
        self.stored = 0  # how many were ever added

    def __len__(self) -> int:
        return self.size

    def add(
        self, obs: np.ndarray, action: int, reward: float, next_obs: np.ndarray, terminated: bool
    ) -> None:
        i = self.pos
        self.obs[i] = obs
        self.next_obs[i] = next_obs
        self.actions[i] = action
        self.rewards[i] = reward
        self.terminated[i] = terminated
        self.pos = (i + 1) % self.capacity
        if self.size < self.capacity:
            self.size += 1
        self.stored += 1

    def sample_indices(self, rng: np.random.Generator, batch_size: int) -> np.ndarray:
        """Uniform with replacement over the stored transitions (Morvan's np.random.choice)."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty memory")
        return rng.integers(0, self.size, size=batch_size)

    def gather(self, idx: np.ndarray) -> ReplaySamples:
        """The transitions at ``idx``, as ``sample`` returns them, but written into buffers that
        are reused by the next call with as many indices (copy a batch to keep it)."""
        n = len(idx)
        if n not in self._batch:
            rows, actions, d = (
                np.empty((n, self._table.shape[1])),
                np.empty(n, dtype=np.int64),
                self.obs.shape[1],
            )
            views = ReplaySamples(
                rows[:, :d], actions, rows[:, 2 * d], rows[:, d : 2 * d], rows[:, 2 * d + 1]
            )
            self._batch[n] = (rows, views)
        rows, views = self._batch[n]
        self._table.take(idx, axis=0, out=rows)
        self.actions.take(idx, out=views.actions)
        return views


# ---------------------------------------------------------------------- networks


def chain_matmul(x: np.ndarray, w: np.ndarray, start: np.ndarray | float, out: np.ndarray) -> np.ndarray:
    """out = start + x @ w as ``paper_repro.agent.qnet`` computes it on every CPU: each output is one chain
    ``start + x[.., 0] w[0, ..] + x[.., 1] w[1, ..] + ...`` over the inner index in order, every
    product and sum rounded on its own (numpy's elementwise multiply and add; BLAS, whose fused and
    reordered sums depend on the CPU, is never called). ``x`` (..., n, k), ``w`` (..., k, m), ``out``
    (..., n, m); ``start`` broadcasts to ``out`` (a bias, or 0)."""
    out[...] = start
    for i in range(w.shape[-2]):
        if x.ndim == 1:  # one observation
            out += x[i] * w[i]
        else:
            out += x[..., :, i : i + 1] * w[..., i : i + 1, :]
    return out


def chain_sum(rows: np.ndarray, out: np.ndarray) -> np.ndarray:
    """out = 0 + rows[0] + rows[1] + ... in order (the kernel's sums over the batch rows)."""
    out[...] = 0.0
    for row in rows:
        out += row
    return out


def forward_layers(
    x: np.ndarray, weights: list[np.ndarray], biases: list[np.ndarray], acts: list[np.ndarray]
) -> np.ndarray:
    """The MLP's forward pass (affine, ReLU, ..., affine) with every layer's output written into
    the preallocated ``acts``; returns ``acts[-1]``. Works for any leading dimensions that
    broadcast (one network, or a stack of networks as in :meth:`DQNLearner.update`)."""
    h = x
    last = len(acts) - 1
    for i in range(last):  # hidden layers: affine, then ReLU in place
        h = chain_matmul(h, weights[i], biases[i], acts[i])
        np.maximum(h, 0.0, out=h)
    return chain_matmul(h, weights[last], biases[last], acts[last])


class QNetwork:
    """Numpy views ``W[i]`` (in x out) and ``b[i]`` over a torch MLP's parameters.

    All parameters live in one flat float64 buffer ``flat`` (a new one, or ``flat`` if given) so
    that the optimiser is a handful of vectorised operations; ``module`` is the torch view of the
    same memory.
    """

    def __init__(self, module: nn.Sequential, flat: np.ndarray | None = None) -> None:
        self.module = module
        linears = [m for m in module if isinstance(m, nn.Linear)]
        total = sum(m.weight.numel() + m.bias.numel() for m in linears)
        if flat is None:
            flat = np.empty(total, dtype=np.float64)
        if flat.shape != (total,) or flat.dtype != np.float64 or not flat.flags.c_contiguous:
            raise ValueError(f"flat must be a contiguous float64 array of {total} parameters")
        self.flat = flat
        flat_t = torch.from_numpy(self.flat)
        self.W: list[np.ndarray] = []
        self.b: list[np.ndarray] = []
        offset = 0
        for m in linears:
            out_f, in_f = m.weight.shape
            w_view = flat_t[offset : offset + out_f * in_f].view(out_f, in_f)
            w_view.copy_(m.weight.detach())
            m.weight.data = w_view  # the module now reads our flat buffer
            offset += out_f * in_f
            b_view = flat_t[offset : offset + out_f]
            b_view.copy_(m.bias.detach())
            m.bias.data = b_view
            offset += out_f
            self.W.append(w_view.numpy().T)  # (in, out) view: x @ W
            self.b.append(b_view.numpy())

    def forward(self, x: np.ndarray) -> np.ndarray:
        """Q-values, shape (batch, 4) for x of shape (batch, 2) (or (4,) for (2,))."""
        h = np.atleast_2d(x)
        last = len(self.W) - 1
        for i, (w, b) in enumerate(zip(self.W, self.b, strict=True)):
            h = chain_matmul(h, w, b, np.empty((*h.shape[:-1], w.shape[1])))
            if i < last:
                np.maximum(h, 0.0, out=h)
        return h if np.ndim(x) > 1 else h[0]

    def buffers(self, batch: int | None) -> list[np.ndarray]:
        """Preallocated outputs of every layer for :meth:`forward_into`: shape (batch, out), or
        (out,) for a single observation when ``batch`` is None."""
        lead = () if batch is None else (batch,)
        return [np.empty((*lead, b.size)) for b in self.b]

    def forward_into(self, x: np.ndarray, acts: list[np.ndarray]) -> np.ndarray:
        """:meth:`forward` writing each layer's output into ``acts`` (from :meth:`buffers`);
        returns ``acts[-1]``. The same operations in the same order, so the same numbers, without
        allocating: at this size a step's cost is the number of numpy calls and allocations."""
        return forward_layers(x, self.W, self.b, acts)

    def copy_from(self, other: QNetwork) -> None:
        self.flat[:] = other.flat


class DQNLearner:
    """Evaluate + target networks and the mini-batch gradient step of Algorithm 3.

    Loss: mean over the batch of (y - Q(s, a))^2, y = r + gamma * max_a' Q_target(s', a')
    (times 1 - terminated when ``terminal_mask``).
    """

    def __init__(
        self,
        hidden: tuple[int, ...],
        *,
        init: str,
        optimizer: str,
        learning_rate: float,
        gamma: float,
        terminal_mask: bool,
        generator: torch.Generator,
    ) -> None:
        eval_module = build_mlp(hidden, init, generator)
        target_module = copy.deepcopy(eval_module)  # the target net starts as a copy: nothing drawn
        # Both networks' parameters in one (2, n) array, row 0 the evaluate net and row 1 the
        # target net, so that update() runs the two forward passes as one stacked matmul per layer
        # (numpy calls the same BLAS gemm on each slice, so the numbers are those of two calls).
        n = sum(p.numel() for p in eval_module.parameters())
        self._params = np.empty((2, n))
        self.eval_net = QNetwork(eval_module, self._params[0])
        self.target_net = QNetwork(target_module, self._params[1])
        self.target_net.copy_from(self.eval_net)
        self._W2: list[np.ndarray] = []  # (2, in, out): [eval W, target W] of each layer
        self._b2: list[np.ndarray] = []  # (2, 1, out)
        offset = 0
        for w in self.eval_net.W:
            n_in, n_out = w.shape
            w2 = self._params[:, offset : offset + w.size].reshape(2, n_out, n_in).transpose(0, 2, 1)
            offset += w.size
            b2 = self._params[:, None, offset : offset + n_out]
            offset += n_out
            assert np.shares_memory(w2, self._params) and np.shares_memory(b2, self._params)  # views
            self._W2.append(w2)
            self._b2.append(b2)
        self.gamma = gamma
        self.lr = learning_rate
        self.terminal_mask = terminal_mask
        self.optimizer = optimizer
        self.grad = np.zeros(n)
        self._gW: list[np.ndarray] = []
        self._gb: list[np.ndarray] = []
        offset = 0
        for w, b in zip(self.eval_net.W, self.eval_net.b, strict=True):
            # same (out, in) layout as the parameter buffer, exposed as (in, out)
            self._gW.append(self.grad[offset : offset + w.size].reshape(w.shape[1], w.shape[0]).T)
            offset += w.size
            self._gb.append(self.grad[offset : offset + b.size])
            offset += b.size
        self._sq = np.zeros(n)  # RMSProp square average / Adam second moment
        self._m = np.zeros(n)  # Adam first moment
        self._tmp = np.empty(n)
        self._WT = [w.T for w in self.eval_net.W]  # (out, in) views for back-propagating delta
        self._scratch: dict[int, _Scratch] = {}  # update()'s buffers, by batch size
        self.steps = 0
        # torch defaults
        self.alpha, self.eps = 0.99, 1e-8
        self.beta1, self.beta2 = 0.9, 0.999

    def update(
        self,
        obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        next_obs: np.ndarray,
        terminated: np.ndarray,
    ) -> float:
        """One gradient step on a mini-batch; returns the batch loss before the step.

        At this size the cost is the number of numpy calls, so every intermediate lives in a
        buffer preallocated per batch size (:class:`_Scratch`) and the two forward passes are one
        stacked pass; the arithmetic is that of the plain TD target below and :meth:`QNetwork.forward`
        operation for operation, so the numbers are bit-identical to the plain version."""
        n = reward.shape[0]
        z = self._scratch.get(n) or self._new_scratch(n)
        # Both forward passes at once: Q_eval(s) in slice 0 and Q_target(s') in slice 1 of every
        # layer's (2, n, out) output, the evaluate net's activations kept for the backward pass.
        z.x[0] = obs
        z.x[1] = next_obs
        forward_layers(z.x, self._W2, self._b2, z.acts2)
        # TD target: y = r + gamma * max_a' Q_target(s', a') [* (1 - terminated)]
        y, tmp = z.y, z.tmp
        np.maximum.reduce(z.q_next, axis=1, out=y)
        if self.terminal_mask:
            np.subtract(1.0, terminated, out=tmp)
            y *= tmp
        y *= self.gamma
        y += reward
        # the error at the taken actions: q[b, action[b]] read through the flat index 4 b + action[b]
        acts, deltas, masks, flat_idx, err = z.acts, z.deltas, z.masks, z.flat_idx, z.err
        np.add(z.row_offset, action, out=flat_idx)
        z.q_flat.take(flat_idx, out=err)
        err -= y
        loss = 0.0
        for e in err:  # the kernel's chain over the batch rows, in order
            loss += float(e) * float(e)
        loss /= n
        # backward: dL/dq is 2 err / B at the taken action, 0 elsewhere
        delta = deltas[-1]
        delta.fill(0.0)
        np.multiply(err, 2.0 / n, out=tmp)
        z.delta_out_flat.put(flat_idx, tmp)
        gW, gb, WT = self._gW, self._gb, self._WT
        for i in range(len(acts) - 1, -1, -1):
            inp = acts[i - 1] if i > 0 else obs
            chain_sum(inp[:, :, None] * delta[:, None, :], gW[i])  # over the batch rows, in order
            chain_sum(delta, gb[i])
            if i > 0:
                chain_matmul(delta, WT[i], 0.0, deltas[i - 1])
                delta = deltas[i - 1]
                np.greater(inp, 0.0, out=masks[i - 1])
                delta *= masks[i - 1]  # ReLU derivative
        self._apply_gradient()
        return loss

    def _new_scratch(self, n: int) -> _Scratch:
        z = self._scratch[n] = _Scratch(self.eval_net, n)
        return z

    def _apply_gradient(self) -> None:
        g, sq, tmp, p = self.grad, self._sq, self._tmp, self.eval_net.flat
        self.steps += 1
        if self.optimizer == "sgd":
            np.multiply(g, self.lr, out=tmp)
            p -= tmp
        elif self.optimizer == "rmsprop":
            # torch.optim.RMSprop: v = a v + (1-a) g^2; p -= lr g / (sqrt(v) + eps)
            sq *= self.alpha
            np.multiply(g, g, out=tmp)
            tmp *= 1.0 - self.alpha
            sq += tmp
            np.sqrt(sq, out=tmp)
            tmp += self.eps
            np.divide(g, tmp, out=tmp)
            tmp *= self.lr
            p -= tmp
        else:
            # torch.optim.Adam (no weight decay, no amsgrad)
            m = self._m
            m *= self.beta1
            m += (1.0 - self.beta1) * g
            sq *= self.beta2
            np.multiply(g, g, out=tmp)
            tmp *= 1.0 - self.beta2
            sq += tmp
            bc1 = 1.0 - self.beta1**self.steps
            bc2 = 1.0 - self.beta2**self.steps
            np.sqrt(sq, out=tmp)
            tmp /= math.sqrt(bc2)
            tmp += self.eps
            np.divide(m, tmp, out=tmp)
            tmp *= self.lr / bc1
            p -= tmp

    def sync_target(self) -> None:
        self.target_net.copy_from(self.eval_net)


class _Scratch:
    """The intermediates of :meth:`DQNLearner.update` for one batch size ``n``."""

    def __init__(self, net: QNetwork, n: int) -> None:
        self.x = np.empty((2, n, net.W[0].shape[0]))  # [obs, next_obs]
        self.acts2 = [np.empty((2, n, b.size)) for b in net.b]  # every layer, [eval(s), target(s')]
        self.acts = [a[0] for a in self.acts2]  # the evaluate net's, for the backward pass
        self.q_next = self.acts2[-1][1]  # Q_target(s', .)
        self.deltas = net.buffers(n)  # dL/d(pre-activation) of every layer
        self.masks = [np.empty(a.shape, dtype=bool) for a in self.acts[:-1]]  # ReLU derivative
        self.q_flat = self.acts[-1].reshape(-1)  # flat views of Q and of dL/dQ
        self.delta_out_flat = self.deltas[-1].reshape(-1)
        n_out = self.acts[-1].shape[1]
        self.row_offset = np.arange(n) * n_out  # flat index of row b's first Q-value
        self.flat_idx = np.empty(n, dtype=np.int64)
        self.y = np.empty(n)
        self.err = np.empty(n)
        self.tmp = np.empty(n)


# ---------------------------------------------------------------------- trainer


def _greedy_path_length(layout: Layout, q_all: np.ndarray) -> int:
    """Steps the greedy policy takes from the start to the goal, or -1 if it never arrives
    (hits an obstacle, bumps a wall, or loops). ``q_all`` holds Q for every cell."""
    greedy = q_all.argmax(axis=1)
    cell, goal = layout.start_cell, layout.goal_cell
    seen = {cell}
    for steps in range(1, layout.size * layout.size + 1):
        nxt = int(layout.next_cell[cell, greedy[cell]])
        if nxt == goal:
            return steps
        if nxt == cell or layout.obstacles.flat[nxt] or nxt in seen:
            return -1
        seen.add(nxt)
        cell = nxt
    return -1


def _net_diff(learner: DQNLearner, obs_free: np.ndarray) -> float:
    """Mean |Q_eval - Q_target| over all free cells and actions (the ``net_diff`` signal, A2)."""
    return float(np.abs(learner.eval_net.forward(obs_free) - learner.target_net.forward(obs_free)).mean())


def train_oracle(config: TrainConfig, seed: int) -> RunResult:
    """Today's numpy ``train`` (before the compiled trainer), unchanged but for its name."""
    streams = seed_streams(seed, config.stream)
    c = config
    t_start = time.perf_counter()

    # -- environment (one layout per seed) ------------------------------------------------
    env = MazeEnv(config=c.maze)
    env.reset(seed=int(streams["layout"].generate_state(1)[0]))
    layout = env.layout
    obs_all = env.obs_table.astype(np.float64)
    free = layout.free_cells
    obs_free = obs_all[free]
    reset_options = {"random_start": c.exploring_starts}

    # -- learner, memory, schedule, explorer -----------------------------------------------
    gen = torch.Generator().manual_seed(int(streams["init"].generate_state(1)[0]))
    learner = DQNLearner(
        c.hidden,
        init=c.init,
        optimizer=c.optimizer,
        learning_rate=c.learning_rate,
        gamma=c.gamma,
        terminal_mask=c.terminal_mask,
        generator=gen,
    )
    net: QNetwork = learner.eval_net
    memory = ReplayMemory(c.memory_size)
    if c.uses_lazy:
        lz = c.lazy
        schedule: EveryN | Lazy = Lazy(
            learning_starts=c.learning_starts,
            threshold=lz.threshold,
            c1=lz.c1,
            c2=lz.c2,
            reverse=lz.reverse,
        )
    else:
        schedule = EveryN(n=c.train_every, learning_starts=c.learning_starts)
    explorer = NoRepetition(layout.next_cell, c.norep_rule) if c.uses_norep else RandomActionPolicy()
    rng = np.random.default_rng(streams["explore"])
    replay_rng = np.random.default_rng(streams["replay"])

    result = RunResult.empty(c, seed, layout.shortest_path_length)
    counters = result.counters
    fields = [k for k in EPISODE_FIELDS if c.record_signals or k not in SIGNAL_FIELDS]
    ep_rec: dict[str, list] = {k: [] for k in fields}
    result.episodes = ep_rec

    step = updates = greedy_forwards = signal_forwards = 0
    random_actions = rep_back = rep_stay = 0
    t_act = t_learn = t_env = t_eval = 0.0
    signal = math.inf  # the lazy schedule's loss signal; inf until the first update
    streak = 0
    solved_episode = -1
    eps, bsz, target_period, max_steps = c.epsilon, c.batch_size, c.target_update, c.max_env_steps
    # The hot loop's callables and constants as locals: at a few tens of µs a step, attribute
    # look-ups and per-step allocations are a visible share of the cost.
    env_step, remember, should_train = env.step, memory.add, schedule.should_train
    coin, draw = rng.random, explorer.draw
    sample_indices, gather, update = memory.sample_indices, memory.gather, learner.update
    greedy_q, act_buffers = net.forward_into, net.buffers(None)  # greedy forward, no allocation
    all_buffers, free_buffers = net.buffers(len(obs_all)), net.buffers(len(obs_free))  # episode ends
    uses_lazy, td_signal = c.uses_lazy, c.lazy.signal == "td_loss"
    random_early, learning_starts = c.random_before_learning, c.learning_starts
    perf = time.perf_counter
    t_loop = perf()

    for episode in range(c.max_episodes):
        obs, _ = env.reset(options=reset_options)
        cell, prev_cell = env.cell, -1
        ep_return, ep_steps, ep_loss_sum, ep_updates = 0.0, 0, 0.0, 0
        while True:
            # -- act: ε-greedy; a random action may be redrawn by the explorer (Alg. 2) ----
            t0 = perf()
            explore = coin() < eps or (random_early and step < learning_starts)
            if explore:
                action = draw(rng, cell, prev_cell)
                random_actions += 1
            else:
                action = int(greedy_q(obs, act_buffers).argmax())
                greedy_forwards += 1
            t1 = perf()
            next_obs, reward, terminated, truncated, _ = env_step(action)
            next_cell = env.cell
            t2 = perf()
            t_act += t1 - t0
            t_env += t2 - t1
            if explore:
                rep_back += next_cell == prev_cell  # A13 definition 1: straight back
                rep_stay += next_cell == cell  # A13 definition 2: bumped, stayed put
            # -- store the transition; the done flag is `terminated` only (A14) -------------
            remember(obs, action, reward, next_obs, terminated)
            step += 1
            ep_return += reward
            ep_steps += 1
            # -- learn when the schedule says so (Alg. 1) -----------------------------------
            if should_train(step, signal):
                batch = gather(sample_indices(replay_rng, bsz))  # views of reused buffers
                loss = update(batch.obs, batch.actions, batch.rewards, batch.next_obs, batch.terminated)
                updates += 1
                ep_updates += 1
                ep_loss_sum += loss
                if updates % target_period == 0:
                    learner.sync_target()
                if uses_lazy:
                    if td_signal:
                        signal = loss
                    else:
                        signal = _net_diff(learner, obs_free)
                        signal_forwards += 2
                t_learn += perf() - t2
            prev_cell, cell, obs = cell, next_cell, next_obs
            if terminated or truncated or step >= max_steps:
                break

        # -- episode end: the solved check (A12) and the Fig 4/9 signals -----------------
        t3 = perf()
        q_all = net.forward_into(obs_all, all_buffers)
        path = _greedy_path_length(layout, q_all)
        optimal = path == layout.shortest_path_length
        streak = streak + 1 if optimal else 0
        q_free = q_all[free]
        q_target_free = learner.target_net.forward_into(obs_free, free_buffers)
        t_eval += perf() - t3
        wall = perf() - t_loop
        ep_rec["steps"].append(ep_steps)
        ep_rec["return"].append(ep_return)
        ep_rec["loss"].append(ep_loss_sum / ep_updates if ep_updates else math.nan)
        if c.record_signals:
            ep_rec["qsum"].append(float(q_free.sum()))
            ep_rec["net_diff"].append(float(np.abs(q_free - q_target_free).mean()))
        ep_rec["path_length"].append(path)
        ep_rec["updates"].append(updates)
        ep_rec["env_steps"].append(step)
        ep_rec["random_actions"].append(random_actions)
        if solved_episode < 0 and streak >= c.solved_k:
            solved_episode = episode + 1
            counters.update(
                solved=True,
                solved_episode=solved_episode,
                solved_step=step,
                solved_updates=updates,
                solved_time_s=wall,
            )
        if c.min_episodes and episode + 1 == c.min_episodes:
            counters.update(budget_time_s=wall, budget_updates=updates, budget_env_steps=step)
        if solved_episode > 0 and c.stop_when_solved and episode + 1 >= c.min_episodes:
            break
        if step >= max_steps:
            break

    counters.update(
        episodes=len(ep_rec["steps"]),
        env_steps=step,
        updates=updates,
        forward_passes=greedy_forwards + 2 * updates + 2 * len(ep_rec["steps"]) + signal_forwards,
        greedy_forwards=greedy_forwards,
        random_actions=random_actions,
        repetitions_back=rep_back,
        repetitions_stay=rep_stay,
        resamples_rejected=explorer.rejected,
        dead_ends=getattr(explorer, "dead_ends", 0),
        final_path_length=ep_rec["path_length"][-1] if ep_rec["path_length"] else -1,
        wall_time_s=perf() - t_loop,
        setup_time_s=t_loop - t_start,
        act_time_s=t_act,
        env_time_s=t_env,
        learn_time_s=t_learn,
        eval_time_s=t_eval,
    )
    result.final_state = {"eval_net": net.flat.tolist()}
    return result
