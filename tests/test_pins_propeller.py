"""Pins of the propeller's airfoil model that kill mutants which survived
``scripts/mutation_run.py propeller`` (docs/mutation.md): the two NACA 0009 presets literally
against thesis Table 3.3 (/work/shared/reference/ccpp-models.md §4), the Reynolds power law on
both sides of the square-root shortcut, and a zero lift slope refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccpp_cosim.model import ModelError
from ccpp_cosim.propeller import airfoil as af

# Thesis Table 3.3 (QPROP format): CL0, CLa [1/rad], CLmin, CLmax, CD0, CD2u, CD2l, CLCD0, REref, REexp.
TABLE_3_3 = dict(cl0=0.0, cla=2.87, clmin=0.0, clmax=0.7, cd0=0.01, cd2u=0.0408, cd2l=0.0408,
                 clcd0=0.0, re_ref=1e5, re_exp=-0.5)


def test_thesis_preset_is_table_3_3_and_the_symmetric_one_differs_only_in_clmin() -> None:
    thesis, symmetric = af.thesis_naca0009(), af.symmetric_naca0009()
    assert {name: getattr(thesis, name) for name in TABLE_3_3} == TABLE_3_3
    assert {name: getattr(symmetric, name) for name in TABLE_3_3} == {**TABLE_3_3, "clmin": -0.7}
    assert thesis.mach_crit == symmetric.mach_crit == 0.7          # QPROP's Mcrit
    assert list(symmetric.params) == [0.0, 2.87, -0.7, 0.7, 0.01, 0.0408, 0.0408, 0.0, 1e5, -0.5, 0.7]


@pytest.mark.parametrize("exponent", [-1.0, -0.7, -0.5000001, 0.5])
def test_reynolds_factor_away_from_minus_one_half_is_the_power_law(exponent: float) -> None:
    """The compiled factor takes a square root for exactly −0.5; a steeper exponent, or +0.5,
    is the power (Re/REref)^REexp (tests/test_propeller_kernel.py covers −0.5, −0.2, 0, 0.3)."""
    params = af.symmetric_naca0009().params
    params[af.RE_EXP] = exponent
    for reynolds in (2e3, 5e4, 3e5, 4e6):
        assert af.reynolds_factor(reynolds, params) == pytest.approx((reynolds / 1e5) ** exponent,
                                                                     rel=1e-14)


def test_drag_at_zero_lift_scales_with_the_reynolds_power() -> None:
    """CD(α = 0) = CD0 (Re/REref)^REexp for the symmetric section below the drag-rise Mach."""
    section = af.symmetric_naca0009()
    reynolds = np.array([2e4, 1e5, 8e5])
    cl, cd = section.coefficients(np.zeros(3), reynolds, np.full(3, 0.1))
    np.testing.assert_array_equal(cl, 0.0)
    np.testing.assert_allclose(cd, 0.01 * (reynolds / 1e5) ** -0.5, rtol=1e-14)


@pytest.mark.parametrize("cla", [0.0, -2.87, math.nan])
def test_a_lift_slope_that_is_not_positive_is_refused(cla: float) -> None:
    with pytest.raises(ModelError, match="cla"):
        af.QpropAirfoil("flat", **{**TABLE_3_3, "cla": cla})


@pytest.mark.parametrize("alpha, cl_limit", [(0.25, 0.5), (-0.25, -0.5)])
def test_at_the_stall_limit_itself_the_section_is_not_stalled(alpha: float, cl_limit: float) -> None:
    """QPROP stalls the section only beyond the limits (CL > CLmax, CL < CLmin): exactly on one,
    CL is the linear value and no stall drag is added, so CL(α) is continuous there."""
    section = af.QpropAirfoil("exact", cl0=0.0, cla=2.0, clmin=-0.5, clmax=0.5, cd0=0.01,
                              cd2u=0.04, cd2l=0.04, clcd0=0.0, re_ref=1e5, re_exp=-0.5)
    cl, cd = section.coefficients(np.array([alpha]), np.array([1e5]), np.array([0.0]))
    assert cl[0] == cl_limit                              # 2.0 × ±0.25, exactly
    assert cd[0] == pytest.approx(0.01 + 0.04 * cl_limit ** 2, rel=1e-15)
