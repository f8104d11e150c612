"""The numba decorator of the robot kernels (plain Python where numba is missing)."""

from __future__ import annotations

from typing import Any

try:
    import numba

    # error_model="numpy": x/0 gives inf/nan instead of raising; cache=True: compiled once per
    # machine, on disk.
    jit = numba.njit(cache=True, nogil=True, error_model="numpy")
except ImportError:  # pragma: no cover - numba is a declared dependency; this keeps it optional

    def jit(func: Any) -> Any:
        return func
