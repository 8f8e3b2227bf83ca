"""Python's float semantics for compiled code (numba), shared by the suite's and the agent's
kernels: where Python's built-ins decide ties and NaN differently from the C library's
fmax/fmin, these decide as Python does, so a compiled form gives the readable form's bits."""
from __future__ import annotations

import numba


@numba.njit(cache=True, nogil=True, inline="always")
def py_max(a, b):
    """Python's max(a, b): the first argument unless the second is greater."""
    return b if b > a else a


@numba.njit(cache=True, nogil=True, inline="always")
def py_min(a, b):
    """Python's min(a, b): the first argument unless the second is less."""
    return b if b < a else a
