"""The evaluate and target Q-networks (Fig 3) and their gradient step.

The networks are ``torch.nn.Sequential`` MLPs (2 -> 10 -> 10 -> 4 by default, ReLU), initialised
from a ``torch.Generator``. At this size the cost of a DQN step is per-call dispatch overhead, not
arithmetic (``shared/MEASURED.md``), so the hot path works on numpy *views* of the very same
parameter storage: a forward pass is a few ``matmul`` calls and the update is hand-written
back-propagation plus the optimiser in place. ``tests/test_qnet.py`` checks that this computes the
same weights as torch autograd with ``torch.optim.RMSprop`` / ``Adam`` on the same mini-batches.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import torch
from torch import nn

__all__ = ["DQNLearner", "QNetwork", "build_mlp", "forward_layers"]


def build_mlp(hidden: tuple[int, ...], init: str, generator: torch.Generator) -> nn.Sequential:
    """2 -> hidden... -> 4 with ReLU; ``init`` is ``torch`` (Linear default) or ``morvan``."""
    sizes = (2, *hidden, 4)
    layers: list[nn.Module] = []
    for i, (fan_in, fan_out) in enumerate(itertools.pairwise(sizes)):
        lin = nn.Linear(fan_in, fan_out, dtype=torch.float64)
        with torch.no_grad():
            if init == "torch":  # what nn.Linear.reset_parameters does, from our generator
                bound = 1.0 / math.sqrt(fan_in)
                lin.weight.uniform_(-bound, bound, generator=generator)
                lin.bias.uniform_(-bound, bound, generator=generator)
            elif init == "morvan":  # tf.random_normal_initializer(0, 0.3), constant 0.1
                lin.weight.normal_(0.0, 0.3, generator=generator)
                lin.bias.fill_(0.1)
            else:
                raise ValueError(f"unknown init {init!r}")
        layers.append(lin)
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


def forward_layers(
    x: np.ndarray, weights: list[np.ndarray], biases: list[np.ndarray], acts: list[np.ndarray]
) -> np.ndarray:
    """The MLP's forward pass (affine, ReLU, ..., affine) with every layer's output written into
    the preallocated ``acts``; returns ``acts[-1]``. Works for any leading dimensions that
    broadcast (one network, or a stack of networks as in :meth:`DQNLearner.update`)."""
    h = x
    last = len(acts) - 1
    for i in range(last):  # hidden layers: affine, then ReLU in place
        np.matmul(h, weights[i], out=acts[i])
        h = acts[i]
        h += biases[i]
        np.maximum(h, 0.0, out=h)
    q = acts[last]
    np.matmul(h, weights[last], out=q)
    q += biases[last]
    return q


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
        h = x
        last = len(self.W) - 1
        for i, (w, b) in enumerate(zip(self.W, self.b, strict=True)):
            h = h @ w + b
            if i < last:
                np.maximum(h, 0.0, out=h)
        return h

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
        target_module = build_mlp(hidden, init, generator)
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

    def td_target(self, reward: np.ndarray, next_obs: np.ndarray, terminated: np.ndarray) -> np.ndarray:
        q_next = self.target_net.forward(next_obs).max(axis=1)
        if self.terminal_mask:
            q_next *= 1.0 - terminated
        return reward + self.gamma * q_next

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
        stacked pass; the arithmetic is that of :meth:`td_target` and :meth:`QNetwork.forward`
        operation for operation, so the numbers are bit-identical to the plain version."""
        n = reward.shape[0]
        z = self._scratch.get(n) or self._new_scratch(n)
        # Both forward passes at once: Q_eval(s) in slice 0 and Q_target(s') in slice 1 of every
        # layer's (2, n, out) output, the evaluate net's activations kept for the backward pass.
        z.x[0] = obs
        z.x[1] = next_obs
        forward_layers(z.x, self._W2, self._b2, z.acts2)
        # TD target, as td_target: y = r + gamma * max_a' Q_target(s', a') [* (1 - terminated)]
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
        loss = float(err @ err) / n
        # backward: dL/dq is 2 err / B at the taken action, 0 elsewhere
        delta = deltas[-1]
        delta.fill(0.0)
        np.multiply(err, 2.0 / n, out=tmp)
        z.delta_out_flat.put(flat_idx, tmp)
        gW, gb, WT = self._gW, self._gb, self._WT
        for i in range(len(acts) - 1, -1, -1):
            inp = acts[i - 1] if i > 0 else obs
            np.matmul(inp.T, delta, out=gW[i])
            np.add.reduce(delta, axis=0, out=gb[i])  # what np.sum(delta, axis=0) calls
            if i > 0:
                np.matmul(delta, WT[i], out=deltas[i - 1])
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


def q_table(flat: np.ndarray | list[float], hidden: tuple[int, ...], obs: np.ndarray) -> np.ndarray:
    """Q-values of ``obs`` (shape (n, 2)) from a stored flat parameter vector, pure numpy.

    ``flat`` is ``RunResult.final_state["eval_net"]``: layer by layer (sizes ``(2, *hidden, 4)``)
    the ``nn.Linear`` weight (out, in) row-major, then its bias; ReLU between layers."""
    flat = np.asarray(flat, dtype=np.float64)
    sizes = (2, *hidden, 4)
    expected = sum(o * i + o for i, o in itertools.pairwise(sizes))
    if flat.shape != (expected,):
        raise ValueError(f"a {'-'.join(map(str, sizes))} net has {expected} parameters, got {flat.shape}")
    h = np.asarray(obs, dtype=np.float64)
    offset = 0
    for k, (n_in, n_out) in enumerate(itertools.pairwise(sizes)):
        w = flat[offset : offset + n_out * n_in].reshape(n_out, n_in)
        offset += n_out * n_in
        b = flat[offset : offset + n_out]
        offset += n_out
        h = h @ w.T + b
        if k < len(sizes) - 2:
            h = np.maximum(h, 0.0)
    return h
