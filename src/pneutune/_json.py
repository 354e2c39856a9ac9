"""One conversion of results to strict JSON, for every file and message the package writes."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def json_safe(obj: Any) -> Any:
    """`obj` made strict-JSON-serialisable: NaN and inf to None (browsers and `json` readers refuse them),
    numpy scalars to Python numbers, tuples to lists, dict keys to str, anything else unknown to its str."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (str, int, bool)) or obj is None:
        return obj
    if isinstance(obj, np.generic):
        return json_safe(obj.item())
    return str(obj)
