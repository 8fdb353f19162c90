"""The generated blocks of REPRODUCE.md and README.md: every number the documents show comes from
a committed file through one of these functions.

A block is the text between ``<!-- BEGIN GENERATED name -->`` and ``<!-- END GENERATED name -->``
(``name`` may carry one argument: ``figure fig6_lazy``). :data:`BLOCKS` maps each name to the
function that renders it and the committed files it reads (paths relative to the repository
root). :func:`regenerate` rewrites every block of :data:`DOCUMENTS` in place (atomic writes) and
returns the files that changed; ``python -m paper_repro report`` is its command line, with
``--check`` for CI. Nothing here trains or needs stored runs.

A file that may not exist yet renders as one line saying so:

* ``expectations/powered_pooled.json`` (the primary answer): ``{"claims": {id: {"primary": bool,
  "direction": str, "size": str | null, "n": int, "ours": float, "ci_low": float, "ci_high":
  float, "paper": float, ...}}}``, with ``expectations/powered.json`` / ``powered_b.json`` (sets A
  and B, the same claim ids, ``reproduce`` summaries).
* ``expectations/bench.json`` (the speed table), the shape of :data:`BENCH_SHAPE`.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import Any

from paper_repro.report.answer import (
    _NEW,
    _OLD,
    CHOSEN_AFTER,
    FIRST_YOKED,
    SUPERSEDED,
    WHY,
    block_answer,
    block_chosen_after,
    block_first_contact,
    block_headline,
    block_moved,
    block_primary,
    block_rules_before_after,
    block_sensitivity,
    block_why,
)
from paper_repro.report.beyond import (
    block_ablations,
    block_ablations_previous,
    block_ablations_primary,
    block_beyond,
    block_beyond_sb3,
    block_lock,
    block_register,
)
from paper_repro.report.figures import block_figure
from paper_repro.report.format import DOCUMENTS, MARKER, POOLED, SET_A, SET_B, Block, UnknownBlock
from paper_repro.report.runs import (
    RUN_SUMMARIES,
    block_artifact_claims,
    block_artifact_commands,
    block_artifact_machine,
    block_check_loop,
    block_cost_model,
    block_powered_protocol,
    block_run_times,
    block_seed_sets,
    block_set_differences,
    block_thresholds,
    block_verdicts,
)
from paper_repro.report.speed import (
    COVERAGE,
    block_compile_profile,
    block_coverage,
    block_logrank,
    block_power,
    block_profile,
    block_speed,
)

BLOCKS: dict[str, Block] = {
    "answer": Block(block_answer, (POOLED, SET_A, SET_B, "expectations/coverage.json")),
    "primary": Block(block_primary, (POOLED, SET_A, SET_B)),
    "sensitivity": Block(block_sensitivity, (POOLED,)),
    "artifact-commands": Block(block_artifact_commands, (*RUN_SUMMARIES.values(), POOLED)),
    "artifact-machine": Block(block_artifact_machine, (*RUN_SUMMARIES.values(), POOLED)),
    "artifact-claims": Block(block_artifact_claims, ("paper_repro/study/claims.py",)),
    "run-times": Block(block_run_times, tuple(RUN_SUMMARIES.values())),
    "check-loop": Block(block_check_loop, ("paper_repro/study/context.py", "paper_repro/study/claims.py")),
    "verdicts": Block(block_verdicts, ("expectations/full.json",)),
    "thresholds": Block(block_thresholds, ("expectations/full.json",)),
    "seed-sets": Block(block_seed_sets, ("expectations/full.json", SET_A, SET_B)),
    "set-differences": Block(block_set_differences, (SET_A, SET_B)),
    "powered-protocol": Block(block_powered_protocol, (SET_A, SET_B)),
    "cost-model": Block(block_cost_model, ("expectations/full.json",)),
    "speed": Block(block_speed, ("expectations/bench.json", "expectations/unit_costs.json")),
    "profile": Block(block_profile, ("expectations/profile.json",)),
    "compile-profile": Block(block_compile_profile, ("expectations/compile_profile.json",)),
    "beyond": Block(
        block_beyond,
        (
            "expectations/beyond_full.json",
            "expectations/beyond_rate_full.json",
            "expectations/beyond_cartpole_quiet.json",
        ),
    ),
    "beyond-sb3": Block(
        block_beyond_sb3, ("expectations/beyond_sb3_full.json", "expectations/beyond_sb3_full_3envs.json")
    ),
    "ablations": Block(block_ablations, ("expectations/ablations_full.json",)),
    "power": Block(block_power, (POOLED,)),
    "coverage": Block(block_coverage, (COVERAGE,)),
    "logrank": Block(block_logrank, (SET_A, SET_B)),
    "ablations-primary": Block(block_ablations_primary, ("expectations/ablations_primary_full.json",)),
    "ablations-previous": Block(
        block_ablations_previous, ("expectations/ablations_full_previous_protocol.json",)
    ),
    "register": Block(block_register, ("docs/ambiguities.md",)),
    "rules-before-after": Block(block_rules_before_after, (*_OLD.values(), *_NEW.values(), POOLED)),
    "chosen-after": Block(block_chosen_after, (CHOSEN_AFTER, FIRST_YOKED)),
    "why": Block(block_why, (WHY,)),
    "headline": Block(block_headline, (POOLED,)),
    "first-contact": Block(block_first_contact, ("expectations/quick.json", "expectations/compile_profile.json")),
    "moved": Block(block_moved, (f"{SUPERSEDED}/<old>.json", "expectations/<new>.json")),
    "lock": Block(block_lock, ("requirements/lock-*.txt",)),
    "figure": Block(block_figure, ("figures/{arg}.png",)),
}


# -- rewriting ------------------------------------------------------------------------------------
def render(root: Path, key: str) -> str:
    """The text of block ``key`` (``name`` or ``name arg``)."""
    name, _, arg = key.partition(" ")
    if name not in BLOCKS:
        raise UnknownBlock(f"unknown generated block {name!r} (known: {', '.join(BLOCKS)})")
    return BLOCKS[name].render(Path(root), arg or None)


def regenerate_text(text: str, root: Path) -> str:
    """``text`` with every generated block re-rendered from the committed files under ``root``."""

    def sub(m: re.Match[str]) -> str:
        key = m.group("key")
        body = render(root, key).rstrip("\n")
        return f"<!-- BEGIN GENERATED {key} -->\n{body}\n<!-- END GENERATED {key} -->"

    begun, paired = text.count("<!-- BEGIN GENERATED "), len(MARKER.findall(text))
    if paired != begun:  # a block the pattern skips would never be regenerated
        raise UnknownBlock(f"{begun} generated blocks begin but {paired} pair with their END marker")
    return MARKER.sub(sub, text)


def regenerate(
    root: Path | str | None = None, *, check: bool = False, documents: tuple[str, ...] = DOCUMENTS
) -> list[Path]:
    """Rewrite every generated block of ``documents`` under ``root`` (default: this checkout) from
    committed files only (``expectations/*.json``, ``docs/ambiguities.md``, the figures' metadata,
    the lock; no stored runs, no training), atomically; return the files that changed (with
    ``check``: that would change, writing nothing). ``reproduce`` and ``figures`` call it at the end
    with ``--update-expectations``."""
    from paper_repro.core.paths import REPO_ROOT
    from paper_repro.store.cache import write_atomic

    root = REPO_ROOT if root is None else Path(root)
    changed = []
    for name in documents:
        path = root / name
        if not path.is_file():
            continue
        old = path.read_text()
        new = regenerate_text(old, root)
        if new != old:
            changed.append(path)
            if not check:
                write_atomic(path, new)
    return changed


def cmd_report(args: Any) -> int:
    """``python -m paper_repro report [--check]``: exit 0, or with ``--check`` 1 if a block is stale."""
    root = Path(args.root)
    if not (root / "REPRODUCE.md").is_file():
        print(
            f"paper_repro: error: {root} has no REPRODUCE.md: --root names a checkout of this package",
            file=sys.stderr,
        )
        return 2
    changed = regenerate(root, check=args.check)
    for path in changed:
        rel = path.relative_to(root) if path.is_relative_to(root) else path
        print(f"{'stale' if args.check else 'rewrote'}: {rel}")
    if not changed:
        print("every generated block is up to date")
    return 1 if (args.check and changed) else 0
