"""The master's per-step screen of the Real bus for NaN and infinities, compiled.

Not a dot product with zeros (x · 0 is 0 only for finite x), cheap as that is: numpy releases the
interpreter lock around BLAS calls, and in a Dask worker every release let the worker's
event-loop thread in, which cost a run of the default system about 20 % of its wall time
(bench/sweep_scaling.py). Not a sum either, which overflows on finite values near 1e308.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ccpp_cosim import numba_cache  # noqa: F401  (kernel cache that survives FMU unpacking)


@njit(cache=True)
def all_finite(values: np.ndarray) -> bool:
    """Whether every entry of ``values`` (a float64 bus, any unit) is finite."""
    for value in values:
        if not math.isfinite(value):
            return False
    return True
