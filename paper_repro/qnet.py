"""The evaluate and target Q-networks (Fig 3) and their gradient step.

The networks are ``torch.nn.Sequential`` MLPs (2 -> 10 -> 10 -> 4 by default, ReLU), initialised
from a ``torch.Generator``. At this size the cost of a DQN step is per-call dispatch overhead, not
arithmetic (``shared/MEASURED.md``), so the hot path works on numpy *views* of the very same
parameter storage: a forward pass is a few ``matmul`` calls and the update is hand-written
back-propagation plus the optimiser in place. ``tests/test_qnet.py`` checks that this computes the
same weights as torch autograd with ``torch.optim.RMSprop`` / ``Adam`` on the same mini-batches.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

__all__ = ["QNetwork", "DQNLearner", "build_mlp"]


def build_mlp(hidden: tuple[int, ...], init: str, generator: torch.Generator) -> nn.Sequential:
    """2 -> hidden... -> 4 with ReLU; ``init`` is ``torch`` (Linear default) or ``morvan``."""
    sizes = (2, *hidden, 4)
    layers: list[nn.Module] = []
    for i, (fan_in, fan_out) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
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


class QNetwork:
    """Numpy views ``W[i]`` (in x out) and ``b[i]`` over a torch MLP's parameters.

    All parameters live in one flat float64 buffer ``flat`` so that the optimiser is a handful of
    vectorised operations; ``module`` is the torch view of the same memory.
    """

    def __init__(self, module: nn.Sequential) -> None:
        self.module = module
        linears = [m for m in module if isinstance(m, nn.Linear)]
        total = sum(m.weight.numel() + m.bias.numel() for m in linears)
        self.flat = np.empty(total, dtype=np.float64)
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
        self.eval_net = QNetwork(build_mlp(hidden, init, generator))
        self.target_net = QNetwork(build_mlp(hidden, init, generator))
        self.target_net.copy_from(self.eval_net)
        self.gamma = gamma
        self.lr = learning_rate
        self.terminal_mask = terminal_mask
        self.optimizer = optimizer
        n = self.eval_net.flat.size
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
        self, obs: np.ndarray, action: np.ndarray, reward: np.ndarray, next_obs: np.ndarray,
        terminated: np.ndarray,
    ) -> float:
        """One gradient step on a mini-batch; returns the batch loss before the step."""
        y = self.td_target(reward, next_obs, terminated)
        net = self.eval_net
        # forward, keeping activations
        acts = [obs]
        h = obs
        last = len(net.W) - 1
        for i, (w, b) in enumerate(zip(net.W, net.b, strict=True)):
            h = h @ w + b
            if i < last:
                np.maximum(h, 0.0, out=h)
            acts.append(h)
        q = acts[-1]
        rows = np.arange(q.shape[0])
        err = q[rows, action] - y
        loss = float(err @ err) / err.size
        # backward: dL/dq is 2 err / B at the taken action, 0 elsewhere
        delta = np.zeros_like(q)
        delta[rows, action] = (2.0 / err.size) * err
        for i in range(last, -1, -1):
            np.matmul(acts[i].T, delta, out=self._gW[i])
            np.sum(delta, axis=0, out=self._gb[i])
            if i > 0:
                delta = delta @ net.W[i].T
                delta *= acts[i] > 0
        self._apply_gradient()
        return loss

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
