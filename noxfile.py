"""nox sessions. Default: ``tests`` and ``lint``. ``reproduce``, ``figures``, ``check``, ``bench`` and
``ablations`` run only when named: ``nox -s reproduce -- --scale quick``."""

from __future__ import annotations

import nox

nox.options.sessions = ["tests", "lint"]
nox.options.reuse_existing_virtualenvs = True

PYTHON = "3.11"
# The CPU build on this machine's disk; an unpinned torch pulls a multi-GB CUDA build.
TORCH = "torch==2.13.0"


def _install(session: nox.Session, *extras: str) -> None:
    session.install(TORCH)
    spec = f".[{','.join(extras)}]" if extras else "."
    session.install("-e", spec)


@nox.session(python=PYTHON)
def tests(session: nox.Session) -> None:
    """Unit, determinism and tiny end-to-end tests (a few minutes)."""
    _install(session, "test", "dask")
    session.run("pytest", *(session.posargs or ["-q"]))


@nox.session(python=PYTHON)
def lint(session: nox.Session) -> None:
    """ruff check."""
    session.install("ruff>=0.6")
    session.run("ruff", "check", "paper_repro", "tests", "experiments", "noxfile.py")


@nox.session(python=PYTHON, default=False)
def reproduce(session: nox.Session) -> None:
    """Every paper artefact from an empty results directory (full scale unless --scale quick)."""
    _install(session)
    session.run("python", "-m", "paper_repro", "reproduce", *session.posargs)


@nox.session(python=PYTHON, default=False)
def figures(session: nox.Session) -> None:
    """Redraw every figure and the summary from stored results, without training."""
    _install(session)
    session.run("python", "-m", "paper_repro", "figures", *session.posargs)


@nox.session(python=PYTHON, default=False)
def check(session: nox.Session) -> None:
    """Compare results/summary.json against the committed expectations."""
    _install(session)
    session.run("python", "-m", "paper_repro", "check", *session.posargs)


@nox.session(python=PYTHON, default=False)
def bench(session: nox.Session) -> None:
    """Our trainer vs Stable-Baselines3 DQN, interleaved; last line `speedup_vs_sb3: X`."""
    _install(session, "bench")
    session.run("python", "-m", "paper_repro.bench", *session.posargs)


@nox.session(python=PYTHON, default=False)
def ablations(session: nox.Session) -> None:
    """Sensitivity of the headline numbers to the ambiguities the paper leaves open."""
    _install(session)
    session.run("python", "experiments/ablations.py", *session.posargs)
