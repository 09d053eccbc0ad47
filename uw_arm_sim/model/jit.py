"""The numba helpers every compiled kernel module shares (kernels, paper_kernels).

:data:`jit` is the one way a kernel is compiled; :func:`arg` is how every array is
handed to one, so that one compiled version serves all calls.
"""
from __future__ import annotations

from typing import Any

import numba
import numpy as np

#: IEEE arithmetic (error_model "numpy"): a diverging state gives inf and NaN, as numpy
#: does, for the caller to see, instead of an exception that would end a whole batch
jit: Any = numba.njit(cache=True, fastmath=False, nogil=True, error_model="numpy")


def arg(a: Any, dtype: Any = np.float64) -> Any:
    """``a`` as the kernels take every array, so that one compiled version serves all
    calls: C-contiguous and writable (a read-only array, e.g. a message's buffer or a
    broadcast view, would be another numba type, compiled anew)."""
    if isinstance(a, np.ndarray) and a.dtype == dtype and a.flags.c_contiguous \
            and a.flags.writeable:
        return a
    return np.array(a, dtype=dtype, order="C")
