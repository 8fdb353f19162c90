"""Shared test setup: SB3 models log into one temporary folder of pytest's, not a new
``/tmp/SB3-<time>`` folder per ``learn()`` (SB3 reads ``SB3_LOGDIR`` when no logger is set)."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(autouse=True, scope="session")
def _sb3_log_folder(tmp_path_factory: pytest.TempPathFactory) -> None:
    os.environ["SB3_LOGDIR"] = str(tmp_path_factory.mktemp("sb3-logs"))
