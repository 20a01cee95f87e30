"""Plain-JSON copies of results: numpy to lists, non-finite floats to None, paths to str."""

from __future__ import annotations

import math

import numpy as np


def to_jsonable(o):
    """A copy of ``o`` that ``json.dumps`` accepts and that has no NaN/inf (they become null)."""
    if isinstance(o, dict):
        return {str(k): to_jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [to_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return to_jsonable(o.tolist())
    if isinstance(o, np.generic):
        return to_jsonable(o.item())
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if hasattr(o, "__fspath__"):
        return str(o)
    return o
