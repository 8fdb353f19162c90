"""The per-run data behind a committed summary, and its recomputation without the run cache.

``data/<scale>.csv.gz`` holds one row per run of every arm the primary endpoints read (the arms
followed to the equal-compute horizon, the yoked controls, the why's arms), with every scalar a
claim reads: the arm, maze, seed, calibration draw, T, the config keys the endpoints read, the
counts at the solve and at the end, the success after the fixed schedule, and the run's wall and
evaluation seconds. :class:`TableSource` serves those rows to ``experiments/primary_endpoints``'
``measure`` in the place of a :class:`~paper_repro.study.context.Context`, so ``verify-data``
recomputes every primary claim (estimates, CIs, Monte-Carlo labels) from the tables alone and
compares them with the committed JSON; the pooled file is recomputed from the two powered sets'
recomputed summaries. ``data/MANIFEST.sha256`` lists every file's sha256.
"""

from __future__ import annotations

import csv
import gzip
import hashlib
import io
import json
import math
import zlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any

from paper_repro.core.paths import REPO_ROOT
from paper_repro.store.result import RunResult

__all__ = [
    "COLUMNS",
    "DATA",
    "SUMMARIES",
    "TableSource",
    "cmd_verify_data",
    "export_rows",
    "read_table",
    "verify",
    "write_manifest",
    "write_table",
]

DATA = REPO_ROOT / "data"
#: The committed summaries with a per-run table, and the pooled file recomputed from two of them.
SUMMARIES = {"full": "full.json", "powered": "powered.json", "powered_b": "powered_b.json"}
POOLED = ("powered_pooled.json", "powered", "powered_b")
#: The table's columns: the arm and run, then the config keys and counts the endpoints read.
KEYS = ("arm", "maze", "seed", "draw", "t_factor", "method", "threshold", "train_rate")
CONFIG = ("learning_starts", "min_episodes", "check_every")
COUNTS = (
    "solved", "solved_step", "solved_updates", "env_steps", "updates", "budget_env_steps", "budget_updates",
    "shortest_path_length", "path_length_after_fixed", "episodes", "wall_time_s", "eval_time_s",
)  # fmt: skip
COLUMNS = (*KEYS, *CONFIG, *COUNTS)
_INTS = {"seed", "draw", *CONFIG, "solved_step", "solved_updates", "env_steps", "updates", "budget_env_steps",
         "budget_updates", "shortest_path_length", "path_length_after_fixed", "episodes"}  # fmt: skip
_FLOATS = {"t_factor", "threshold", "train_rate", "wall_time_s", "eval_time_s"}


# ---------------------------------------------------------------------------------- the rows
def _arms(ctx: Any) -> Iterable[tuple[str, str, float, list[RunResult | None]]]:
    """(arm, maze, T factor, runs in seed order) of every arm ``primary_endpoints`` reads."""
    from paper_repro.study.claims import PRIMARY_METHODS, RHOS
    from paper_repro.study.scales import MAZE_IDS, WHY_MAZE

    p = ctx.protocol
    mazes = [m for m in p.mazes if m in MAZE_IDS]
    paper = getattr(p, "arm_set", "paper") == "paper"
    for maze in mazes:
        for method in ("traditional", *PRIMARY_METHODS) if paper else ("lazy",):
            yield f"followed.{method}", maze, 1.0, ctx.followed(method, maze)
        yield "yoked", maze, 1.0, ctx.yoked(maze)
        if paper and getattr(p, "tuning_seeds", 0):
            for rho in RHOS:
                for arm in ("fixed", "norep_fixed"):
                    yield f"tuned.{arm}.{rho}", maze, 1.0, ctx.tuned(arm, maze, rho)
        if paper and maze in getattr(p, "aa_mazes", ()):
            yield "aa", maze, 1.0, ctx.aa(maze)
        if paper and getattr(p, "pooled_t", False):
            yield "pooled_t", maze, 1.0, ctx.pooled_t(maze)
    if WHY_MAZE in mazes:
        for f in ctx.protocol.why_factors:
            yield "followed.lazy", WHY_MAZE, f, ctx.followed("lazy", WHY_MAZE, f)
            yield "yoked", WHY_MAZE, f, ctx.yoked(WHY_MAZE, f)


def _row(arm: str, maze: str, seed: int, draw: int, factor: float, r: RunResult) -> dict[str, Any]:
    c, cfg = r.counters, r.config
    k = cfg.min_episodes
    paths = r.episodes.get("path_length", [])
    return {
        "arm": arm, "maze": maze, "seed": seed, "draw": draw, "t_factor": factor, "method": cfg.method,
        "threshold": cfg.lazy.threshold if cfg.uses_lazy else None,
        "train_rate": cfg.train_rate,
        **{name: getattr(cfg, name) for name in CONFIG},
        "solved": bool(c["solved"]), "solved_step": c.get("solved_step"), "solved_updates": c.get("solved_updates"),
        "env_steps": c["env_steps"], "updates": c["updates"], "budget_env_steps": c.get("budget_env_steps"),
        "budget_updates": c.get("budget_updates"), "shortest_path_length": c.get("shortest_path_length"),
        "path_length_after_fixed": int(paths[k - 1]) if k and len(paths) >= k else None,
        "episodes": c.get("episodes"), "wall_time_s": c.get("wall_time_s"), "eval_time_s": c.get("eval_time_s"),
    }  # fmt: skip


def export_rows(ctx: Any) -> list[dict[str, Any]]:
    """One row per run of every arm the primary endpoints read (a run missing from the store is
    left out: its claim pair is dropped alike when recomputed)."""
    rows = []
    for arm, maze, factor, runs in _arms(ctx):
        for seed, r in zip(ctx.protocol.seeds_for(maze), runs, strict=True):
            if r is not None:
                rows.append(_row(arm, maze, seed, ctx.draw_of(maze, seed), factor, r))
    return rows


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, float):
        return repr(v)  # the shortest text that reads back as the same float
    return str(v)


def write_table(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """``rows`` as gzip'd CSV (a fixed header, ``repr`` floats, no timestamp: the same rows give the
    same bytes), written atomically."""
    from paper_repro.store.cache import write_atomic

    text = io.StringIO()
    w = csv.writer(text, lineterminator="\n")
    w.writerow(COLUMNS)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in COLUMNS])
    buf = io.BytesIO()
    with gzip.GzipFile(fileobj=buf, mode="wb", mtime=0, filename="") as g:
        g.write(text.getvalue().encode())
    write_atomic(path, buf.getvalue())


def read_table(path: Path) -> list[dict[str, Any]]:
    """The rows of a table :func:`write_table` wrote; a file that is not one (damaged, truncated,
    not gzip'd) raises one line, a ValueError."""
    try:
        return _read_rows(path)
    except (OSError, EOFError, zlib.error, csv.Error, UnicodeDecodeError) as e:
        raise ValueError(f"{path} is not a readable table ({type(e).__name__}: {e})") from None


def _read_rows(path: Path) -> list[dict[str, Any]]:
    with gzip.open(path, "rt", newline="") as f:
        reader = csv.DictReader(f)
        if tuple(reader.fieldnames or ()) != COLUMNS:
            raise ValueError(f"{path}: columns {reader.fieldnames} are not {list(COLUMNS)}")
        out = []
        for raw in reader:
            row: dict[str, Any] = {}
            for k, v in raw.items():
                if v == "":
                    row[k] = None
                elif k == "solved":
                    row[k] = v == "1"
                elif k in _INTS:
                    row[k] = int(v)
                elif k in _FLOATS:
                    row[k] = float(v)
                else:
                    row[k] = v
            out.append(row)
    return out


def write_manifest(directory: Path = DATA) -> Path:
    """``MANIFEST.sha256``: ``<sha256>  <path>`` for every other file of ``directory``."""
    from paper_repro.store.cache import write_atomic

    lines = [f"{hashlib.sha256(p.read_bytes()).hexdigest()}  {p.name}" for p in sorted(directory.iterdir())
             if p.is_file() and p.name != "MANIFEST.sha256"]  # fmt: skip
    path = directory / "MANIFEST.sha256"
    write_atomic(path, "\n".join(lines) + "\n")
    return path


def check_manifest(directory: Path = DATA) -> list[str]:
    """The files whose sha256 differs from the manifest's, or that it misses or names in vain."""
    manifest = directory / "MANIFEST.sha256"
    if not manifest.is_file():
        return [f"{manifest} is missing"]
    listed = dict(reversed(line.split(None, 1)) for line in manifest.read_text().splitlines() if line.strip())
    bad = []
    files = {p.name for p in directory.iterdir() if p.is_file() and p.name != "MANIFEST.sha256"}
    for name in sorted(files | set(listed)):
        if name not in listed:
            bad.append(f"{name}: not in the manifest")
        elif name not in files:
            bad.append(f"{name}: in the manifest, not in {directory}")
        elif hashlib.sha256((directory / name).read_bytes()).hexdigest() != listed[name]:
            bad.append(f"{name}: its sha256 differs from the manifest's")
    return bad


# ------------------------------------------------------------------------------ a table as a source
class _Run:
    """A table row as the endpoint functions read a run: ``counters``, ``config``, ``episodes``."""

    def __init__(self, row: dict[str, Any]) -> None:
        self.counters = {k: row[k] for k in COUNTS if k != "path_length_after_fixed"}
        self.config = SimpleNamespace(**{k: row[k] for k in CONFIG}, method=row["method"])
        k, path = row["min_episodes"], row["path_length_after_fixed"]
        # success_after_fixed_schedule reads the path length of episode min_episodes only
        self.episodes = {"path_length": [0] * (k - 1) + [path]} if k and path is not None else {}


@dataclass
class _DeclaredProtocol:
    mazes: tuple[str, ...]
    seeds: dict[str, tuple[int, ...]]
    why_factors: tuple[float, ...]
    n_resamples: int
    calibration_per_seed: int = 0
    tuning_seeds: int = 0
    aa_mazes: tuple[str, ...] = ()
    pooled_t: bool = False
    arm_set: str = "paper"

    def seeds_for(self, maze: str) -> tuple[int, ...]:
        return self.seeds[maze]


@dataclass
class TableSource:
    """What ``primary_endpoints.measure`` reads of a context, served from a per-run table and its
    summary: the mazes, seeds, calibration draws, the budget, the resample count and the arms."""

    rows: list[dict[str, Any]]
    summary: dict[str, Any]
    protocol: _DeclaredProtocol = field(init=False)
    budget: int = field(init=False)

    def __post_init__(self) -> None:
        from paper_repro.study.scales import SCALES

        declared = self.summary["protocol"]
        scale = SCALES.get(self.summary["scale"])  # a summary written before its protocol recorded these
        why = tuple(declared["why_factors"]) if "why_factors" in declared else scale.why_factors
        n_resamples = declared.get("n_resamples") or scale.n_resamples
        mazes = tuple(self.summary["mazes"])
        seeds = {m: tuple(s for s in self.summary["seeds"] if any(r["maze"] == m and r["seed"] == s for r in self.rows))
                 for m in mazes}  # fmt: skip
        newer = {k: declared[k] for k in ("calibration_per_seed", "tuning_seeds", "pooled_t", "arm_set") if k in declared}
        if "aa_mazes" in declared:
            newer["aa_mazes"] = tuple(declared["aa_mazes"])
        self.protocol = _DeclaredProtocol(mazes, seeds, why, n_resamples, **newer)
        self.budget = int(dict(self.summary["protocol"]["overrides"]).get("max_env_steps", 300_000))
        self._runs: dict[tuple[str, str, float], dict[int, _Run]] = {}
        self._draw: dict[tuple[str, int], int] = {}
        for r in self.rows:
            self._runs.setdefault((r["arm"], r["maze"], r["t_factor"]), {})[r["seed"]] = _Run(r)
            self._draw[(r["maze"], r["seed"])] = r["draw"]

    def draw_of(self, maze: str, seed: int) -> int:
        return self._draw[(maze, seed)]

    def _arm(self, arm: str, maze: str, t_factor: float) -> list[Any]:
        runs = self._runs.get((arm, maze, t_factor), {})
        return [runs.get(s) for s in self.protocol.seeds_for(maze)]

    def followed(self, method: str, maze: str, t_factor: float = 1.0) -> list[Any]:
        return self._arm(f"followed.{method}", maze, t_factor)

    def tuned(self, arm: str, maze: str, rho: str) -> list[Any]:
        return self._arm(f"tuned.{arm}.{rho}", maze, 1.0)

    def n_star(self, maze: str, rho: str) -> int:
        return int(self.summary["tuning"][maze][rho]["n_star"])

    def aa(self, maze: str) -> list[Any]:
        return self._arm("aa", maze, 1.0)

    def pooled_t(self, maze: str) -> list[Any]:
        return self._arm("pooled_t", maze, 1.0)

    def pooled_threshold(self, maze: str) -> float:
        return float(self.summary["calibration"]["pooled_threshold"][maze])

    def yoked(self, maze: str, t_factor: float = 1.0) -> list[Any]:
        return self._arm("yoked", maze, t_factor)


# ------------------------------------------------------------------------------------- verify
def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        if a is None or b is None:
            return a is b
        if math.isnan(a) and math.isnan(b):
            return True
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    return a == b


_NUMBERS = ("ours", "ci_low", "ci_high", "n")
_COMPARED = (*_NUMBERS, "direction", "size", "equivalence", "verdict")


def _labels_comparable(summary: dict[str, Any], key: str = "claims_registry") -> bool:
    """Whether ``summary``'s labels were decided by the registry in force now: a label decided by an
    earlier registry (a rule declared since, before its rerun) is not recompared, its numbers are."""
    from paper_repro.store.provenance import registry_hash

    return summary.get(key) == registry_hash()


def _compare(
    name: str, got: dict[str, Any], committed: dict[str, Any], claims: Iterable[str], *, labels: bool = True
) -> list[str]:
    bad = []
    for cid in claims:
        if cid not in committed["claims"]:
            bad.append(f"{name}: {cid} is not in the committed summary")
            continue
        if cid not in got:
            bad.append(f"{name}: {cid} was not recomputed from the table")
            continue
        for key in _COMPARED if labels else _NUMBERS:
            x, y = got[cid].get(key), committed["claims"][cid].get(key)
            if not _same(x, y):
                bad.append(f"{name}: {cid} {key} recomputed {x!r}, committed {y!r}")
        mine, theirs = got[cid].get("details") or {}, committed["claims"][cid].get("details") or {}
        for key in _DETAILS if labels else _DETAILS_NUMBERS:
            x, y = _dig(mine, key), _dig(theirs, key)
            if y is not None and not _deep_same(x, y):
                bad.append(f"{name}: {cid} details.{key} recomputed {x!r}, committed {y!r}")
    return bad


#: The details of the first screen compared too: the sensitivity readings, the log-rank test, P(solves
#: sooner), and (with the labels) the Monte-Carlo agreement of the bootstrap seeds.
_DETAILS_NUMBERS = ("sensitivity", "logrank", "p_faster")
_DETAILS = (*_DETAILS_NUMBERS, "monte_carlo.agreement")


def _dig(d: dict[str, Any], dotted: str) -> Any:
    for part in dotted.split("."):
        if not isinstance(d, dict):
            return None
        d = d.get(part)  # type: ignore[assignment]
    return d


def _deep_same(a: Any, b: Any) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_deep_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_deep_same(x, y) for x, y in zip(a, b, strict=True))
    return _same(a, b)


def _check_thresholds(name: str, rows: list[dict[str, Any]], summary: dict[str, Any]) -> list[str]:
    """Under the complete algorithm (A71): every lazy evaluation run of the table at T × 1 ran with the T
    the summary records for its seed, calibrated on the seeds the summary names for it."""
    per_seed = (summary.get("calibration") or {}).get("per_seed")
    if not per_seed:
        return []
    declared = summary.get("protocol") or {}
    k, start = declared.get("calibration_per_seed"), declared.get("calibration_start")
    bad = []
    for maze, seeds in per_seed.items():
        t_of = {int(x["seed"]): float(x["threshold"]) for x in seeds}
        for i, x in enumerate(seeds):
            if k and start is not None and list(x["calibration_seeds"]) != list(range(start + k * i, start + k * (i + 1))):
                bad.append(f"{name}: {maze} seed {x['seed']} names calibration seeds {x['calibration_seeds']}, not its own (A71)")
        for r in rows:
            if r["maze"] == maze and r["arm"] in ("followed.lazy", "followed.combined") and r["t_factor"] == 1.0:
                t = t_of.get(int(r["seed"]))
                if t is None or r["threshold"] is None or not math.isclose(float(r["threshold"]), round(t, 6), abs_tol=1e-12):
                    bad.append(f"{name}: {maze} seed {r['seed']} {r['arm']} ran at T {r['threshold']}, its calibration gives {t}")
    return bad


def recompute(rows: list[dict[str, Any]], summary: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Every primary claim (and the yoked control and the why) of ``summary`` from ``rows`` alone:
    ``primary_endpoints.measure`` on a :class:`TableSource`, then the family labels."""
    from paper_repro.study.primary import primary_claims
    from paper_repro.study.rules import decide, decide_families

    ms = primary_claims(TableSource(rows, summary))
    for m in ms:
        decide(m)
    decide_families(ms)
    return {m.claim: m.to_dict() for m in ms}


def verify(root: Path = REPO_ROOT, *, progress: bool = True) -> list[str]:
    """Every committed summary with a table recomputed from it, and the pooled file from the two
    powered sets' recomputed claims; the mismatches (empty: every number and label agrees). A
    ``root`` without ``data/`` and ``expectations/``, or a ``data/`` that differs from its manifest,
    raises one line (ValueError) before anything is recomputed."""
    from paper_repro.study.pooling import pool

    data, expectations = root / "data", root / "expectations"
    absent = [f"{d.name}/" for d in (data, expectations) if not d.is_dir()]
    if absent:
        raise ValueError(
            f"{root} is not a checkout of the repository (no {' and no '.join(absent)}): "
            "--root takes the checkout's top folder"
        )
    damaged = check_manifest(data)
    if damaged:  # a table that is not the committed one: recomputing from it would say nothing
        raise ValueError(
            f"{data} does not match its MANIFEST.sha256: {'; '.join(damaged)} "
            "(git checkout -- data/ restores the committed tables)"
        )
    bad: list[str] = []
    recomputed: dict[str, dict[str, Any]] = {}
    for scale, name in SUMMARIES.items():
        table = data / f"{scale}.csv.gz"
        if not table.is_file():
            bad.append(f"{table} is missing")
            continue
        committed = json.loads((expectations / name).read_text())
        rows = read_table(table)
        bad += _check_thresholds(name, rows, committed)
        got = recompute(rows, committed)
        if progress:
            print(f"{name}: {len(got)} claims recomputed from {table.name}")
        same = _labels_comparable(committed)
        if progress and not same:
            print(f"{name}: decided under registry {committed.get('claims_registry')}, not the current one: "
                  "its numbers are compared, its labels are not (they predate the rules declared since)")  # fmt: skip
        bad += _compare(name, got, committed, got, labels=same)
        recomputed[scale] = {**committed, "claims": {**committed["claims"], **got}}
    name, a, b = POOLED
    if a in recomputed and b in recomputed:
        committed = json.loads((expectations / name).read_text())
        got = pool(recomputed[a], recomputed[b], n_resamples=committed.get("n_resamples", 19_999))
        if progress:
            print(f"{name}: {len(got['claims'])} claims pooled from the two recomputed sets")
        bad += _compare(name, got["claims"], committed, got["claims"], labels=_labels_comparable(committed, "registry_now"))
    return bad


def cmd_verify_data(args: Any) -> int:
    """``python -m paper_repro verify-data``: exit 0 when every recomputed claim agrees, else 1; a
    root that is not a checkout, or a data/ that differs from its manifest: one line, exit 2."""
    bad = verify(Path(args.root))
    for line in bad:
        print(f"mismatch: {line}")
    print("every primary claim agrees with the committed JSON" if not bad else f"{len(bad)} mismatches")
    return 0 if not bad else 1


def cmd_export_data(args: Any) -> int:
    """``python -m paper_repro export-data --scale S``: the per-run table of a scale's stored runs
    (``--results-dir``), then the manifest."""
    from paper_repro.study.context import build_context

    ctx = build_context(args, offline=True)
    rows = export_rows(ctx)
    out = Path(args.out) if args.out else DATA / f"{ctx.protocol.name}.csv.gz"
    write_table(rows, out)
    write_manifest(out.parent)
    print(f"{len(rows)} runs -> {out}")
    return 0
