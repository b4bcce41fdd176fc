"""One switch for the compiled hot path.

The world's inner loop (plant derivative, RK4, thrusters) is written as plain
functions over float64 arrays so numba can compile it. With ``NETPEN_NO_JIT=1``
(or without numba) the very same functions run as ordinary Python: that is the
readable reference implementation, and a test compares the two.
"""

from __future__ import annotations

import os

JIT_ENABLED = os.environ.get("NETPEN_NO_JIT", "") not in ("1", "true", "yes")

try:  # pragma: no cover - exercised implicitly
    import numba
except ImportError:  # pragma: no cover - numba is a default dependency
    numba = None
    JIT_ENABLED = False


def njit(func=None, *, reassociate: bool = False):
    """Compile ``func`` with numba (cached on disk) unless JIT is disabled.

    ``reassociate=True`` lets LLVM reorder floating-point sums and fuse multiply-adds
    (fastmath flags ``reassoc`` and ``contract`` only: no finite-math or NaN assumptions) so a
    reduction loop can use SIMD; its results differ from the written order by rounding.
    """
    if func is None:
        return lambda f: njit(f, reassociate=reassociate)
    if not JIT_ENABLED:
        return func
    fastmath = {"reassoc", "contract"} if reassociate else False
    return numba.njit(cache=True, fastmath=fastmath, nogil=True)(func)
