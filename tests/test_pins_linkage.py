"""Pins of the linkage kinematics that kill mutants which survived ``scripts/mutation_run.py
linkage`` (docs/mutation.md): the compiled 3×3 solve of the Newton steps against LAPACK. A wrong
Cramer's-rule component does not change what ``forward`` returns (the damped Newton iteration
still reaches the root, its residual is checked), only how it gets there, so no round trip sees it.
"""

from __future__ import annotations

import numpy as np
import pytest

from ccpp_cosim.linkage import kinematics


@pytest.mark.parametrize("seed", range(5))
def test_compiled_3x3_solve_equals_lapack(seed: int) -> None:
    rng = np.random.default_rng(seed)
    matrix = rng.normal(size=(3, 3)) + 3.0 * np.eye(3)
    rhs = rng.normal(size=3)
    ok, *x = kinematics._solve3(matrix, *rhs)
    assert ok
    np.testing.assert_allclose(x, np.linalg.solve(matrix, rhs), rtol=1e-12, atol=1e-14)


def test_compiled_3x3_solve_refuses_a_singular_matrix() -> None:
    singular = np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 1.0, 5.0]])
    ok, *_ = kinematics._solve3(singular, 1.0, 2.0, 3.0)
    assert not ok


def test_newton_step_matrix_of_the_linear_part_solves_the_linear_start() -> None:
    """The linear start of the solve: M x = L − p0 for the Table 1 linear terms, by LAPACK."""
    offsets, linear = kinematics._OFFSETS, kinematics._LINEAR
    target = np.array([0.1, -0.05, 0.2])
    ok, *x = kinematics._solve3(linear, *(target - offsets))
    assert ok
    np.testing.assert_allclose(linear @ np.array(x) + offsets, target, rtol=0, atol=1e-15)
