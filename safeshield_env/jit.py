"""The one home of the numba decorator: every compiled kernel (robot, shield, policies) uses
``jit`` from here; plain Python where numba is missing."""

from __future__ import annotations

from typing import Any

#: Floating-point relaxations of the kernels: none, so results are IEEE-exact and bit-identical
#: wherever a kernel is compiled or inlined (env and shield then agree to the bit by
#: construction). ``{"contract"}`` (fused multiply-add) halves the cost here (controller step
#: 2.0 -> 1.4 us, 6-step plan prediction 35 -> 18 us, benchmarks/robot_speed.py) and the
#: bit-identity tests still pass on this machine, but the agreement then rests on the compiler
#: fusing the same operations in every context.
FASTMATH: frozenset[str] = frozenset()

try:
    import numba

    # error_model="numpy": x/0 gives inf/nan instead of raising; cache=True: compiled once per
    # machine, on disk.
    jit = numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=set(FASTMATH))
except ImportError:  # pragma: no cover - numba is a declared dependency; this keeps it optional

    def jit(func: Any) -> Any:
        return func
