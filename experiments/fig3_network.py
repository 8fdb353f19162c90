"""Fig 3 / §4.1: the Q-network, drawn from the network the runs actually build.

The layer sizes, weight shapes and activations are read off the ``torch.nn.Sequential`` that
``paper_repro.agent.qnet.build_mlp`` makes from the runs' configuration (the paper's "input 2×10,
hidden 10×10, output 10×4" are the weight shapes of a 2 -> 10 -> 10 -> 4 net). The networks of
the architecture ablations (``experiments/ablations.py``, A7 and A20) are drawn the same way in
the panels beside it; ``network(config)`` / ``draw_network(ax, config)`` draw any other.
"""

from __future__ import annotations

import itertools
import sys
from pathlib import Path
from typing import Any

import torch
from torch import nn

from paper_repro.agent.qnet import build_mlp
from paper_repro.core.config import TrainConfig
from paper_repro.env.maze import ACTION_NAMES
from paper_repro.plotting import figure
from paper_repro.scripts import cli_main
from paper_repro.study.claims import Measurement
from paper_repro.study.context import Context

NAME = "fig3_network"
CLAIMS: list[str] = []

MAX_NODES = 10  # a wider layer is drawn as its first and last nodes around a gap
INPUT_NAMES = ("Δrow / size", "Δcol / size")  # the observation (agent - goal) / size (A6)


def network(config: TrainConfig) -> dict[str, Any]:
    """The layers of the Q-network ``config`` builds: units per layer, and per ``nn.Linear`` its
    weight shape (in x out, the paper's notation), parameter count and the activation after it."""
    modules = list(build_mlp(config.hidden, config.init, torch.Generator()))
    layers = []
    for i, m in enumerate(modules):
        if isinstance(m, nn.Linear):
            after = modules[i + 1] if i + 1 < len(modules) else None
            layers.append(
                {
                    "shape": (m.in_features, m.out_features),
                    "params": m.weight.numel() + m.bias.numel(),
                    "activation": None if after is None else type(after).__name__,
                }
            )
    units = [layers[0]["shape"][0]] + [layer["shape"][1] for layer in layers]
    return {
        "units": units,
        "layers": layers,
        "params": sum(layer["params"] for layer in layers),
        "label": "-".join(map(str, units)),
    }


def _shown(units: int) -> list[float]:
    """Vertical positions of the drawn nodes of a layer (centred; a gap for wide layers)."""
    if units <= MAX_NODES:
        return [i - (units - 1) / 2 for i in range(units)]
    half = MAX_NODES // 2
    return [i - MAX_NODES / 2 for i in range(half)] + [i + 1 - MAX_NODES / 2 + half for i in range(half)]


def draw_network(ax: Any, config: TrainConfig, title: str = "") -> dict[str, Any]:
    net = network(config)
    units = net["units"]
    ys = [[-v for v in _shown(u)] for u in units]  # first node on top
    for x, (a, b) in enumerate(itertools.pairwise(ys)):
        for ya in a:
            for yb in b:
                ax.plot([x, x + 1], [ya, yb], color="0.6", lw=0.4, alpha=0.6, zorder=1)
    last = len(units) - 1
    for x, (u, y) in enumerate(zip(units, ys, strict=True)):
        color = "tab:blue" if x == 0 else "tab:red" if x == last else "tab:gray"
        ax.scatter([x] * len(y), y, s=60, color=color, zorder=3, ec="k", lw=0.5)
        if u > MAX_NODES:
            ax.text(x, 0, "⋮", ha="center", va="center", fontsize=14)
        kind = "input" if x == 0 else "output" if x == last else f"hidden {x}"
        ax.text(x, max(y) + 1.0, f"{kind}\n{u} units", ha="center", va="bottom", fontsize=8)
    for y, name in zip(ys[0], INPUT_NAMES, strict=True):
        ax.text(-0.12, y, name, ha="right", va="center", fontsize=7.5)
    for y, name in zip(ys[-1], ACTION_NAMES, strict=True):
        ax.text(last + 0.12, y, f"Q({name})", ha="left", va="center", fontsize=7.5)
    bottom = min(min(y) for y in ys) - 1.0
    for x, layer in enumerate(net["layers"]):
        n_in, n_out = layer["shape"]
        act = f"then {layer['activation']}" if layer["activation"] else "no activation"
        text = f"W {n_in}×{n_out}\n+ b ({n_out})\n{act}"
        ax.text(x + 0.5, bottom, text, ha="center", va="top", fontsize=7.5)
    ax.set_xlim(-0.9, last + 0.9)
    ax.set_ylim(bottom - 2.6, max(max(y) for y in ys) + 2.4)
    ax.set_axis_off()
    ax.set_title(f"{title}{net['label']}, {net['params']} parameters")
    return net


def ablation_configs(ctx: Context) -> dict[str, TrainConfig]:
    """The configs of the ablation variants that change the network (``hidden``)."""
    from paper_repro.experiments.ablations import VARIANTS as variants  # only when drawn
    maze = ctx.protocol.mazes[0]
    return {
        name: ctx.specs("traditional", [maze], **common)[0].config
        for name, (_, common, _lazy) in variants.items()
        if "hidden" in common
    }


def measure(ctx: Context) -> list[Measurement]:
    return []


def draw(ctx: Context) -> list[Path]:
    used = ctx.specs("traditional", [ctx.protocol.mazes[0]])[0].config
    extra = ablation_configs(ctx)
    fig, axes = figure(1 + len(extra), 1, width=3.6, height=3.6)
    draw_network(axes[0, 0], used, "Fig 3 (used): ")
    for ax, (name, config) in zip(axes[0, 1:], extra.items(), strict=True):
        draw_network(ax, config, f"ablation {name.split()[0]}: ")
    return ctx.savefig(fig, NAME)


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
