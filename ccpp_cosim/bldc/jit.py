"""The one compile decorator of the BLDC kernels.

``error_model="numpy"`` drops Python's zero-division checks from the inner loops; the fast-math
flags allow reassociation and fused multiply-add but keep IEEE NaN and infinity semantics (the
kernels compare against ``math.inf``). The import of :mod:`numba_cache` registers the cache
locator before any kernel is defined.
"""

from __future__ import annotations

from numba import njit

from ccpp_cosim import numba_cache  # noqa: F401  (registers the cache locator first)

FAST_MATH = {"contract", "arcp", "nsz", "reassoc"}


def kernel(func):
    """Compile ``func`` with numba, cached on disk (see :mod:`ccpp_cosim.numba_cache`)."""
    return njit(cache=True, error_model="numpy", fastmath=FAST_MATH)(func)
