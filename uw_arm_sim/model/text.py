"""Values in error texts as a user writes them: 0.5 and [0.5, 1.0], never array(0.5),
np.float64(0.5) or PosixPath('...'). ROS-free, numpy only."""
from __future__ import annotations

from pathlib import PurePath
from typing import Any

import numpy as np


def plain(value: Any) -> str:
    """A number, an array, a sequence of numbers or a path as written in a YAML file."""
    if isinstance(value, PurePath):
        return str(value)
    if isinstance(value, str):
        return repr(value)
    try:
        arr = np.asarray(value)
    except (ValueError, TypeError):
        return repr(value)
    if arr.dtype.kind not in "biuf":
        return repr(value)
    if arr.ndim == 0:
        item = arr.item()
        return str(item).lower() if isinstance(item, bool) else repr(item)
    return "[" + ", ".join(plain(v) for v in arr.ravel()) + "]"
