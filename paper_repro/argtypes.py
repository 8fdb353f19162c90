"""Shared argparse pieces: one-line errors and validated number types.

Every command of the package (``python -m paper_repro ...``, the experiment scripts, the
benchmark) rejects bad input with one line on stderr and exit code 2, never a usage dump or a
traceback.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

__all__ = ["OneLineParser", "integer_at_least", "nonneg_float", "nonneg_int", "positive_int"]


class OneLineParser(argparse.ArgumentParser):
    """argparse, but errors are one line (no usage dump) with exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def integer_at_least(minimum: int, message: str) -> Callable[[str], int]:
    """An argparse type accepting integers >= ``minimum``; ``message`` is formatted with ``text``."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(message.format(text=repr(text))) from None
        if v < minimum:
            raise argparse.ArgumentTypeError(message.format(text=repr(text)))
        return v

    return parse


nonneg_int = integer_at_least(0, "expected a non-negative integer, got {text}")
positive_int = integer_at_least(1, "expected a positive integer, got {text}")


def nonneg_float(text: str) -> float:
    """A finite number >= 0 (rejects nan and inf)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}") from None
    if not (math.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text!r}")
    return v
