"""Table I and §4.1: the configuration actually used, beside the paper's."""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

from paper_repro.core.config import TrainConfig, make_config
from paper_repro.env.maze import ACTION_NAMES
from paper_repro.scripts import cli_main
from paper_repro.study.claims import Measurement
from paper_repro.study.context import Context

NAME = "table1"
CLAIMS = [
    "setup.mazes",
    "setup.actions",
    "setup.net",
    "table1.lr",
    "table1.gamma",
    "table1.eps",
    "table1.batch",
    "table1.memory",
    "table1.rewards",
    "setup.runs",
]


def _config(ctx: Context) -> TrainConfig:
    return ctx.spec(ctx.protocol.mazes[0], "traditional", 0).config


def measure(ctx: Context) -> list[Measurement]:
    c = _config(ctx)
    m = c.maze
    mazes = ",".join(
        f"{mz.maze.size}x{mz.maze.size}:{mz.maze.n_obstacles}"
        for mz in (make_config(name) for name in ctx.protocol.mazes)
    )
    net = "-".join(str(x) for x in (2, *c.hidden, 4))
    out = [
        Measurement("setup.mazes", mazes),
        Measurement("setup.actions", ",".join(ACTION_NAMES)),
        Measurement(
            "setup.net", net, details={"reading": "2->10->10->4, ReLU (A7); Morvan's code has 2->10->4"}
        ),
        Measurement("table1.lr", c.learning_rate),
        Measurement("table1.gamma", c.gamma),
        Measurement("table1.eps", c.epsilon),
        Measurement("table1.batch", c.batch_size),
        Measurement("table1.memory", c.memory_size),
        Measurement("table1.rewards", f"{m.reward_wall:g}/{m.reward_obstacle:g}/{m.reward_goal:g}"),
        Measurement("setup.runs", len(ctx.protocol.seeds)),
    ]
    return out


def table_markdown(ctx: Context) -> str:
    """Every config field with its value and its source (the field's docstring)."""
    import dataclasses

    c = _config(ctx)
    rows = ["| field | value | source |", "|---|---|---|"]
    for obj, prefix in ((c, ""), (c.maze, "maze."), (c.lazy, "lazy.")):
        docs = _field_docs(type(obj))
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            if dataclasses.is_dataclass(v):
                continue
            rows.append(f"| `{prefix}{f.name}` | `{v}` | {docs.get(f.name, '')} |")
    return "\n".join(rows)


def _field_docs(cls: type) -> dict[str, str]:
    """The string literal under each field (the CleanRL/SB3 convention used in config.py), the
    fields of its base classes too (``DQNConfig``'s shared fields)."""
    import ast
    import dataclasses
    import inspect

    docs: dict[str, str] = {}
    for klass in reversed([k for k in cls.__mro__ if dataclasses.is_dataclass(k)]):
        body = ast.parse(inspect.getsource(klass)).body[0].body  # type: ignore[attr-defined]
        for a, b in itertools.pairwise(body):
            if isinstance(a, ast.AnnAssign) and isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant):
                docs[a.target.id] = " ".join(str(b.value.value).split())  # type: ignore[union-attr]
    return docs


def draw(ctx: Context) -> list[Path]:
    path = ctx.figures_dir / "table1.md"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("# Table I: the configuration used\n\n" + table_markdown(ctx) + "\n")
    return [path]


if __name__ == "__main__":
    sys.exit(cli_main(sys.modules[__name__]))
