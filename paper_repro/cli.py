"""Command line: ``python -m paper_repro train|reproduce|check|figures|report|pool|calibrate-costs ...``.

Bad input gets one line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from paper_repro.argtypes import OneLineParser, add_sweep_arguments, nonneg_float, nonneg_int, positive_int
from paper_repro.core.config import LAZY_METHODS, METHODS, ConfigError, make_config, make_env_config

__all__ = ["main"]

#: The methods whose schedule reads the lazy threshold T (``TrainConfig.uses_lazy``).


def _parse_override(text: str) -> tuple[str, Any]:
    key, sep, raw = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"override must be KEY=VALUE, got {text!r}")
    try:
        value = json.loads(raw)
    except json.JSONDecodeError:
        value = raw  # a bare string such as adam
    if isinstance(value, list):
        value = tuple(value)
    return key, value


def _add_train(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train",
        help="train one DQN run and print its summary",
        description="Train one DQN run on a maze with one of the paper's methods.",
    )
    p.add_argument("--maze", default="10x10", help="10x10, 15x15, 20x20 (the paper's) or NxN[:OBSTACLES]")
    p.add_argument(
        "--env",
        default=None,
        metavar="ID",
        help="a Gymnasium id (Box observation, Discrete action) instead of a maze, e.g. CartPole-v1: "
        "RL Baselines3 Zoo's tuned DQN values; methods traditional (the zoo's schedule) and lazy",
    )
    p.add_argument(
        "--method", default="traditional", choices=METHODS, help="which method (default traditional)"
    )
    p.add_argument("--seed", type=nonneg_int, default=0, help="the run's seed (default 0)")
    p.add_argument("--threshold", type=nonneg_float, default=None, help="lazy threshold T (our units)")
    p.add_argument("--max-episodes", type=nonneg_int, default=None, help="the maze's episode budget (not with --env)")
    p.add_argument(
        "--set",
        dest="overrides",
        type=_parse_override,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override any config field, e.g. --set optimizer=adam --set lazy.c2=4 (repeatable)",
    )
    p.add_argument("--json", action="store_true", help="print the run summary as one JSON object")
    p.set_defaults(func=_cmd_train)


def _cmd_train(args: argparse.Namespace) -> int:
    overrides = dict(args.overrides)
    if args.threshold is not None:
        if args.method not in LAZY_METHODS:
            raise ConfigError(
                f"--threshold sets T of the lazy schedule; --method {args.method} has none: "
                f"use --method {' or '.join(LAZY_METHODS)}, or drop --threshold"
            )
        overrides["lazy.threshold"] = args.threshold
    if args.max_episodes is not None:
        overrides["max_episodes"] = args.max_episodes
    summary, lines = (_train_maze if args.env is None else _train_env)(args, overrides)
    print(json.dumps(summary) if args.json else "\n".join(lines))
    return 0


def _threshold_line(config: Any, args: argparse.Namespace) -> list[str]:
    """The T a lazy run used and where it came from (none for a method without the lazy schedule)."""
    if not config.uses_lazy:
        return []
    t = config.lazy.threshold
    if args.threshold is not None:
        source = "--threshold"
    elif any(key in ("lazy", "lazy.threshold") for key, _ in args.overrides):
        source = "--set lazy.threshold"
    else:
        source = "the package default, calibrated on the 10x10 maze; pass --threshold"
    return [f"  T {t:g} ({source})"]


def _greedy_path(s: dict[str, Any]) -> str:
    """The final greedy rollout: its length, or that it does not reach the goal (length -1)."""
    if s["final_path_length"] is None or s["final_path_length"] < 0:
        return f"greedy path does not reach the goal (shortest {s['shortest_path_length']})"
    return f"greedy path {s['final_path_length']} steps (shortest {s['shortest_path_length']})"


def _train_maze(args: argparse.Namespace, overrides: dict[str, Any]) -> tuple[dict[str, Any], list[str]]:
    from paper_repro.agent.trainer import train

    config = make_config(args.maze, args.method, **overrides)
    s = train(config, args.seed).summary()
    verdict = (
        f"solved at episode {s['solved_episode']} (env step {s['solved_step']}, {s['solved_time_s']:.2f} s)"
        if s["solved"]
        else f"not solved within {config.max_episodes} episodes"
    )
    return s, [
        f"maze {s['maze']}  method {s['method']}  seed {s['seed']}: {verdict}",
        *_threshold_line(config, args),
        f"  {_greedy_path(s)}; "
        f"{s['episodes']} episodes, {s['env_steps']} env steps, {s['updates']} gradient updates",
        f"  random actions {s['random_actions']}, straight back {s['repetitions_back']}, "
        f"bumps {s['repetitions_stay']}, resamples rejected {s['resamples_rejected']}",
        f"  training {s['wall_time_s']:.2f} s + episode-end checks {s['eval_time_s']:.2f} s "
        f"({s['eval_checks']} checks); compile {s['compile_time_s']:.2f} s",
    ]


def _train_env(args: argparse.Namespace, overrides: dict[str, Any]) -> tuple[dict[str, Any], list[str]]:
    """``train --env ID``: a Gymnasium task on the zoo's values (the classic-control study)."""
    from paper_repro.agent.gym_trainer import make_env
    from paper_repro.agent.trainer import train

    if args.method in ("norep", "combined"):
        raise ConfigError(
            f"--method {args.method} removes repetitions with the maze's transition model (§3.2); "
            f"{args.env} has none: use --method traditional or lazy"
        )
    make_env(args.env).close()  # an unknown id or unsupported spaces: one line, before any work
    config = make_env_config(args.env, args.method, **overrides)
    result = train(config, args.seed)
    s = result.summary()
    for k in ("reward_threshold", "final_eval_return"):
        s[k] = result.counters[k]
    verdict = (
        f"reached {s['reward_threshold']:g} at env step {s['solved_step']} ({s['solved_time_s']:.2f} s)"
        if s["solved"]
        else f"did not reach {s['reward_threshold']:g} within {config.max_env_steps} env steps"
    )
    return s, [
        f"env {args.env}  method {s['method']}  seed {s['seed']}: {verdict}",
        *_threshold_line(config, args),
        f"  final greedy eval return {s['final_eval_return']:.1f} ({config.env.eval_episodes} episodes); "
        f"{s['episodes']} episodes, {s['env_steps']} env steps, {s['updates']} gradient updates",
        f"  training {s['wall_time_s']:.2f} s + evaluations {s['eval_time_s']:.2f} s "
        f"({s['eval_checks']} evaluations); compile {s['compile_time_s']:.2f} s",
    ]


def _cmd_check(args: argparse.Namespace) -> int:
    from paper_repro.core.paths import repo_relative
    from paper_repro.study.check import (
        LOCK,
        check_table,
        committed_reference,
        compare,
        load_summary,
        lock_difference,
        lock_versions,
    )

    summary = load_summary(args.summary)
    expected = committed_reference(summary) if args.expected is None else args.expected
    rows = compare(summary, load_summary(expected), timing=args.timing)
    print(f"{repo_relative(args.summary)} against {repo_relative(expected)} (timing: {args.timing})")
    for line in check_table(rows):
        print(line)
    packages = (summary.get("provenance") or {}).get("packages") or {}
    if LOCK.is_file() and (line := lock_difference(packages, lock_versions(LOCK.read_text()))):
        print(line)  # information only (versions are not a claim); the count line stays last
    failed = sum(not c.passed for c in rows)
    print(f"{len(rows) - failed} passed, {failed} failed")
    return 1 if failed else 0


# -- the handlers: each imports its command's module when it runs, so --help stays light ----------------
def _cmd_reproduce(args: argparse.Namespace) -> int:
    from paper_repro.reproduce import cmd_reproduce

    return cmd_reproduce(args)


def _cmd_figures(args: argparse.Namespace) -> int:
    from paper_repro.reproduce import cmd_figures

    return cmd_figures(args)


def _cmd_report(args: argparse.Namespace) -> int:
    from paper_repro.report.blocks import cmd_report

    return cmd_report(args)


def _cmd_verify_data(args: argparse.Namespace) -> int:
    from paper_repro.study.dataset import cmd_verify_data

    return cmd_verify_data(args)


def _cmd_export_data(args: argparse.Namespace) -> int:
    from paper_repro.study.dataset import cmd_export_data

    return cmd_export_data(args)


def _cmd_pool(args: argparse.Namespace) -> int:
    from paper_repro.study.pooling import cmd_pool

    return cmd_pool(args)


def _add_reproduce(sub: argparse._SubParsersAction) -> None:
    for name, func, text in (
        (
            "reproduce",
            _cmd_reproduce,
            "every paper table and figure from an empty results directory (--resume keeps stored runs, --fresh deletes them)",
        ),
        ("figures", _cmd_figures, "redraw every figure and the summary from stored runs, without training"),
    ):
        p = _subcommand(sub, name, text)
        add_sweep_arguments(p, resume=None if name == "figures" else "ask")
        p.add_argument(
            "--figures-dir",
            type=Path,
            default=None,
            help="where figures go (default: RESULTS/figures; with --update-expectations at full scale "
            "on the committed seeds, figures/)",
        )
        p.add_argument(
            "--update-expectations",
            action="store_true",
            help="the maintainers' rerun: also write the committed summary (expectations/<scale>.json: "
            "the full, quick and powered scales on their own seeds), the committed figures/ (full scale) "
            "and rebuild the documents' generated blocks (python -m paper_repro report); by default "
            "everything goes under the results directory and check compares it with the committed files",
        )
        p.set_defaults(func=func)
    p = sub.add_parser(
        "check",
        help="compare a summary with the committed reference of its scale",
        description="Compare a reproduce summary with the committed reference (by default "
        "expectations/<scale>.json of the summary's scale): a table of every claim's committed and "
        "reproduced number and its check tolerance; exit 1 if any claim is outside it.",
    )
    p.add_argument("--summary", type=Path, default=Path("results/summary.json"), help="summary to check")
    p.add_argument(
        "--expected",
        type=Path,
        default=None,
        help="the reference (default: the committed expectations/<scale>.json of the summary's scale: "
        "full, quick, powered or powered_b)",
    )
    p.add_argument(
        "--timing",
        choices=("strict", "counts"),
        default="counts",
        help="counts (default): every claim from deterministic runs strictly; for wall-time claims "
        "the deterministic counts behind them exactly, their wall-clock number only noted if it moved; "
        "strict: every verdict and number, wall-clock ones too (the same machine only)",
    )
    p.set_defaults(func=_cmd_check)


def _subcommand(sub: argparse._SubParsersAction, name: str, text: str, more: str = ".") -> OneLineParser:
    """A subcommand whose help is ``text`` and whose description is ``text`` capitalised, then ``more``."""
    return sub.add_parser(name, help=text, description=text[0].upper() + text[1:] + more)


def _add_report(sub: argparse._SubParsersAction) -> None:
    p = _subcommand(
        sub,
        "report",
        "rebuild every generated block of REPRODUCE.md and README.md from committed files",
        " (expectations/*.json, docs/ambiguities.md, the figures' metadata): no stored runs, no training.",
    )
    p.add_argument("--check", action="store_true", help="write nothing; exit 1 if any block would change")
    from paper_repro.core.paths import REPO_ROOT

    p.add_argument("--root", type=Path, default=REPO_ROOT, help="the repository checkout (default: this one)")
    p.set_defaults(func=_cmd_report)


def _add_data(sub: argparse._SubParsersAction) -> None:
    from paper_repro.argtypes import add_sweep_arguments
    from paper_repro.core.paths import REPO_ROOT

    p = _subcommand(
        sub,
        "verify-data",
        "recompute every primary claim of every committed summary from the per-run tables in data/",
        " (no run cache, no training) and compare it with the committed JSON: the same numbers and labels.",
    )
    p.add_argument("--root", type=Path, default=REPO_ROOT, help="the repository checkout (default: this one)")
    p.set_defaults(func=_cmd_verify_data)
    p = _subcommand(
        sub,
        "export-data",
        "write the per-run table of a scale's stored runs (data/<scale>.csv.gz) and data/MANIFEST.sha256",
        " (the arms the primary endpoints read; reads the results directory, trains nothing).",
    )
    add_sweep_arguments(p, resume=None)
    p.add_argument("--out", type=Path, default=None, help="the table (default: data/<scale>.csv.gz)")
    p.set_defaults(func=_cmd_export_data)


def _add_calibrate_costs(sub: argparse._SubParsersAction) -> None:
    from paper_repro.core.paths import EXPECTATIONS

    p = _subcommand(
        sub,
        "calibrate-costs",
        "measure the unit costs of the modelled time on this machine and write them as JSON",
        " (cost_calibration: each piece of the compiled loop repeated alone, for every maze; SB3's "
        "step and update where it is installed).",
    )
    p.add_argument(
        "--units", type=positive_int, default=20_000, help="repetitions per unit cost (default 20000)"
    )
    p.add_argument("--seed", type=nonneg_int, default=0, help="seed of the measured pieces (default 0)")
    p.add_argument(
        "--out",
        type=Path,
        default=EXPECTATIONS / "unit_costs.json",
        help="the JSON file (default: the committed one)",
    )
    p.set_defaults(func=_cmd_calibrate_costs)


def _cmd_calibrate_costs(args: argparse.Namespace) -> int:
    from paper_repro.cost_calibration import calibrate

    doc = calibrate(args.out, args.units, args.seed)
    for k, v in doc["costs"].items():
        print(f"{k}: {v:.3f}")
    print(f"wrote {args.out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="paper_repro",
        description="Reproduction of 'Effective Lazy Training Method for Deep Q-Network'.",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    _add_train(sub)
    _add_reproduce(sub)
    _add_report(sub)
    p = sub.add_parser(
        "pool",
        help="pool two seed sets' summaries (primary claims) and check the replication",
        description="The primary claims of two disjoint seed sets analysed together (strata: maze x set), "
        "and per claim whether set B replicates set A. Reads the two summaries only.",
    )
    p.add_argument("--a", required=True, metavar="JSON", help="set A's summary, e.g. expectations/powered.json")
    p.add_argument("--b", required=True, metavar="JSON", help="set B's summary, e.g. expectations/powered_b.json")
    p.add_argument("--out", required=True, metavar="JSON", help="where the pooled summary goes")
    p.set_defaults(func=_cmd_pool)
    _add_data(sub)
    _add_calibrate_costs(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    func = args.func
    try:
        return int(func(args) or 0)
    except (ConfigError, ValueError, OSError) as e:
        print(f"{parser.prog}: error: {e}", file=sys.stderr)
        return 2
    except SystemExit as e:
        if isinstance(e.code, str):  # SystemExit("... error: ...") is a one-line message, not a crash
            print(e.code, file=sys.stderr)
            return 2
        raise


if __name__ == "__main__":
    sys.exit(main())
