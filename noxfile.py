"""nox sessions. Default: ``tests`` and ``lint``. ``reproduce``, ``figures``, ``check``, ``bench`` and
``ablations`` run only when named: ``nox -s reproduce -- --scale quick``.

Interpreter: no session names a Python version, so each runs on the interpreter nox itself runs on
(nox's default for ``python=None``). Any Python that pyproject's ``requires-python`` (>=3.11) allows
works: install nox with it (``python3.12 -m pip install nox``), or pick another installed one with
``nox -P 3.13``. A list of versions would instead skip the missing ones, and under ``CI=true`` nox
makes a missing interpreter an error.
"""

from __future__ import annotations

import nox

nox.options.sessions = ["tests", "lint"]
nox.options.reuse_existing_virtualenvs = True

# Pinned: an unpinned torch pulls a newer multi-GB CUDA build. The CPU build of torch 2.13.0 lies on
# this project's machines as a local file for CPython 3.11 only; on 3.12 or 3.13 pip takes torch 2.13.0
# from the package registry instead, the default Linux build with its CUDA libraries (19 nvidia-*,
# cuda-* and triton packages, several GB). It runs on CPU all the same; only the download differs.
TORCH = "torch==2.13.0"
TORCH_LOCAL_PYTHON = "3.11"


def _install(session: nox.Session, *extras: str) -> None:
    version = session.run_install(
        "python", "-c", "import sys; print('%d.%d' % sys.version_info[:2])", silent=True
    )
    if isinstance(version, str) and version.strip() != TORCH_LOCAL_PYTHON:
        session.warn(
            f"Python {version.strip()}: no local CPU wheel of {TORCH} (it is for {TORCH_LOCAL_PYTHON}); "
            "pip downloads the registry's build with its CUDA libraries (several GB)"
        )
    session.install(TORCH)
    spec = f".[{','.join(extras)}]" if extras else "."
    session.install("-e", spec)


@nox.session
def tests(session: nox.Session) -> None:
    """Unit, determinism and tiny end-to-end tests (a few minutes)."""
    _install(session, "test", "dask", "sb3", "zoo", "stats")
    session.run("pytest", *(session.posargs or ["-q"]))


@nox.session
def lint(session: nox.Session) -> None:
    """ruff check."""
    session.install("ruff>=0.6")
    session.run("ruff", "check", "paper_repro", "tests", "experiments", "noxfile.py")


@nox.session(default=False)
def reproduce(session: nox.Session) -> None:
    """Every paper artefact from an empty results directory (full scale unless --scale quick)."""
    _install(session, "stats")
    session.run("python", "-m", "paper_repro", "reproduce", *session.posargs)


@nox.session(default=False)
def figures(session: nox.Session) -> None:
    """Redraw every figure and the summary from stored results, without training."""
    _install(session, "stats")
    session.run("python", "-m", "paper_repro", "figures", *session.posargs)


@nox.session(default=False)
def check(session: nox.Session) -> None:
    """Compare results/summary.json against the committed expectations."""
    _install(session)
    session.run("python", "-m", "paper_repro", "check", *session.posargs)


@nox.session(default=False)
def bench(session: nox.Session) -> None:
    """Our trainer vs Stable-Baselines3 DQN, interleaved; last line `speedup_vs_sb3: X`."""
    _install(session, "bench")
    session.run("python", "-m", "paper_repro.bench", *session.posargs)


@nox.session(default=False)
def ablations(session: nox.Session) -> None:
    """Sensitivity of the headline numbers to the ambiguities the paper leaves open."""
    _install(session, "stats")
    session.run("python", "experiments/ablations.py", *session.posargs)


@nox.session(default=False)
def beyond(session: nox.Session) -> None:
    """Issue 15: lazy learning on CartPole-v1, Acrobot-v1, MountainCar-v0 against the zoo's tuned DQN
    (full scale unless ``-- --scale quick``); not part of the paper's reproduction."""
    _install(session, "stats")
    session.run("python", "experiments/beyond_classic_control.py", *session.posargs)
