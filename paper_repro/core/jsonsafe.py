"""The one NaN-to-null conversion of the package: JSON has no NaN or infinity.

Runs, claims, summaries and the ablation table all go through :func:`json_safe` before
``json.dumps(..., allow_nan=False)``; readers map ``null`` back to NaN where a number is expected.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import Any

import numpy as np

__all__ = ["JsonRecord", "json_safe"]


def json_safe(obj: Any) -> Any:
    """``obj`` with NaN/inf floats as None, numpy scalars as Python numbers, tuples as lists and
    mapping keys as strings (as ``json.dumps`` would write them), recursively."""
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        if all(type(v) is float for v in obj):  # a run's per-episode columns: the fast path
            return [v if math.isfinite(v) else None for v in obj]
        return [json_safe(v) for v in obj]
    return obj


class JsonRecord:
    """Mixin for the frozen result dataclasses of the statistics modules: ``to_dict()`` is their
    fields as plain JSON-safe Python (NaN as None)."""

    def to_dict(self) -> dict[str, Any]:
        return json_safe(asdict(self))  # type: ignore[call-overload]
