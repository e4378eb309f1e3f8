"""Hypothesis settings shared by the property tests (tests/test_properties_*.py).

Derandomised: the examples are a function of the test's source (and of the Hypothesis
version), so CI and every local run try the same inputs, a failure reproduces anywhere from its
printed example, and no example database is written into the work tree. The price is that a run
never explores beyond that set; before a release, ``CCPP_HYPOTHESIS_EXPLORE=N`` (an integer)
runs every property with N times the examples from a fresh random seed, which does explore.
No deadline: the physics kernels compile on first use, and timing is not what these test.
Hypothesis's own files (the patch with a failing example it writes at the end of a failed
run) go to the temp dir, not into the work tree.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

os.environ.setdefault("HYPOTHESIS_STORAGE_DIRECTORY",
                      str(Path(tempfile.gettempdir()) / "ccpp-cosim-hypothesis"))

from hypothesis import HealthCheck, settings  # noqa: E402

EXPLORE_FACTOR = int(os.environ.get("CCPP_HYPOTHESIS_EXPLORE", "0") or 0)


def bounded(max_examples: int) -> settings:
    """Settings of one property: at most ``max_examples`` examples, derandomised (or, with
    ``CCPP_HYPOTHESIS_EXPLORE`` set, that many times more, at random)."""
    if EXPLORE_FACTOR > 0:
        return settings(max_examples=max_examples * EXPLORE_FACTOR, deadline=None,
                        database=None, suppress_health_check=[HealthCheck.too_slow])
    return settings(max_examples=max_examples, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])
