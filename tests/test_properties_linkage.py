"""Linkage kinematics both ways for all reachable inputs (paper eq. 2–13, Table 1).

- inverse then forward: every setting in the paper's ranges (collective ±29°, cyclics ±20°)
  comes back to 1e-6° (near a cyclic axis the settings go as the square root of the normalised
  tilt, so a rounding-level 1e-16 in (b, c) is already ~1e-7°; away from the axes it is 1e-11°);
- forward then inverse: every actuator triple that forward accepts (drawn from the box round the
  reachable set, and close to it just inside and outside the ranges) goes back to itself to
  2e-8 in: the polynomial solve's residual is 1e-13 in, but forward clamps settings up to its
  1e-6° range tolerance beyond the limits onto them, which moves a displacement by up to
  1e-6° × 0.0093 in/° (the collective's stroke per degree, Table 1's p_j1 / 29°).
"""

from __future__ import annotations

import numpy as np
from hypothesis import assume, example, given
from hypothesis import strategies as st

from ccpp_cosim.linkage import kinematics
from ccpp_cosim.linkage.settings import COLLECTIVE_MAX_DEG, CYCLIC_MAX_DEG

from property_settings import bounded

SETTING_TOL_DEG = 1e-6
DISPLACEMENT_TOL_IN = 2e-8

collective = st.floats(-COLLECTIVE_MAX_DEG, COLLECTIVE_MAX_DEG)
cyclic = st.floats(-CYCLIC_MAX_DEG, CYCLIC_MAX_DEG)
settings = st.tuples(collective, cyclic, cyclic)

# Box round the image of the setting ranges [in] (the corners' displacements, rounded out).
BOX_LOW, BOX_HIGH = -0.70, 0.62
displacements = st.tuples(*(st.floats(BOX_LOW, BOX_HIGH) for _ in range(3)))


@bounded(300)
@given(setting=settings)
@example((29.0, 20.0, 20.0))
@example((-29.0, -20.0, 20.0))
@example((0.0, 1e-300, -20.0))
def test_forward_inverts_inverse_over_the_setting_ranges(setting: tuple[float, float, float]
                                                         ) -> None:
    back = np.array(kinematics.forward(kinematics.inverse(*setting)))
    np.testing.assert_allclose(back, setting, rtol=0, atol=SETTING_TOL_DEG)


def _round_trip_of_displacements(lengths: np.ndarray) -> None:
    try:
        setting = kinematics.forward(lengths)
    except kinematics.UnreachableError:
        assume(False)
        return
    again = kinematics.inverse(*setting)
    np.testing.assert_allclose(again, lengths, rtol=0, atol=DISPLACEMENT_TOL_IN)


@bounded(300)
@given(lengths=displacements)
def test_inverse_inverts_forward_over_reachable_displacements(
        lengths: tuple[float, float, float]) -> None:
    _round_trip_of_displacements(np.array(lengths))


@bounded(200)
@given(setting=st.tuples(st.floats(-COLLECTIVE_MAX_DEG - 1e-3, COLLECTIVE_MAX_DEG + 1e-3),
                         st.floats(-CYCLIC_MAX_DEG - 1e-3, CYCLIC_MAX_DEG + 1e-3),
                         st.floats(-CYCLIC_MAX_DEG - 1e-3, CYCLIC_MAX_DEG + 1e-3)),
       nudge=st.tuples(*(st.floats(-1e-5, 1e-5) for _ in range(3))))
def test_inverse_inverts_forward_at_the_edges_of_the_reachable_set(
        setting: tuple[float, float, float], nudge: tuple[float, float, float]) -> None:
    """Displacements at and just beyond the range limits: forward either refuses them or
    returns settings whose displacements are the given ones."""
    _round_trip_of_displacements(kinematics.inverse(*setting) + np.array(nudge))
