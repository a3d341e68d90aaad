"""Reports of actions as JSON-ready data: what ``to_dict()`` returns must dump with
``json.dumps(..., allow_nan=False)``."""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np


def json_ready(obj: Any) -> Any:
    """``obj`` with NaN/inf replaced by None (never valid JSON), paths as str, tuples and arrays
    as lists and numpy scalars as Python numbers, recursively."""
    if isinstance(obj, bool | np.bool_):
        return bool(obj)
    if isinstance(obj, int | np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if isinstance(obj, dict):
        return {k: json_ready(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple | np.ndarray):
        return [json_ready(v) for v in obj]
    return obj
