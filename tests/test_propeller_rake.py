"""Blade rake (ccpp_cosim.propeller.geometry / elements): side thrust at zero collective.

The paper (§3) attributes lateral thrust to the blades' unbalanced thrust together with their
rake. The momentum argument, stated: a blade pushes the water along the normal of its span; a
blade raked aft by ε has that normal tilted outward by ε, so of a blade thrust T_b a part
T_b·sin ε points radially outward. Under cyclic pitch at zero collective the blade thrusts are a
pure once-per-revolution unbalance, T_b(ψ) = T₁ cos(ψ − φ) (most thrust at the pitch maximum φ,
as much negative thrust opposite), and their outward parts add up to a side force
N_b T₁ sin ε / 2 towards φ — the in-plane drag forces of the unraked rotor cancel there. The same
unbalance gives the hub moment M = N_b T₁ r_c / 2 with r_c its centre of pressure, so

    F_side = sin ε · M / r_c,   r_c = ¾ (R⁴ − r_h⁴)/(R³ − r_h³)

for a thrust harmonic that grows as r² (the blade speed squared at a fixed pitch excess).
"""

from __future__ import annotations

import math

import pytest

from ccpp_cosim.model import ModelError
from ccpp_cosim.propeller import geometry, loads
from ccpp_cosim.propeller.model import Propeller

OMEGA = 600.0 * math.pi / 30.0


def _rotor(rake_deg: float) -> geometry.Rotor:
    return geometry.underwater_ccpp().with_changes(rake=math.radians(rake_deg))


def test_unraked_rotor_has_no_side_force_at_zero_collective() -> None:
    plain = loads.revolution_averaged(_rotor(0.0), OMEGA, 0.0, 0.0, 5.0, 0.0)
    assert math.hypot(plain.force_y, plain.force_z) < 1e-9
    assert abs(plain.moment_z) > 0.5                         # only the hub moment


@pytest.mark.parametrize("rake_deg", [5.0, 10.0])
def test_rake_side_force_has_the_sign_and_size_of_the_momentum_argument(rake_deg: float) -> None:
    rotor = _rotor(rake_deg)
    radius, hub = rotor.radius, rotor.hub_radius
    centre = 0.75 * (radius ** 4 - hub ** 4) / (radius ** 3 - hub ** 3)
    for cyclic1, cyclic2 in ((5.0, 0.0), (0.0, 5.0), (-3.0, 4.0)):
        raked = loads.revolution_averaged(rotor, OMEGA, 0.0, 0.0, cyclic1, cyclic2)
        moment = math.hypot(raked.moment_y, raked.moment_z)
        expected = math.sin(math.radians(rake_deg)) * moment / centre
        force = math.hypot(raked.force_y, raked.force_z)
        assert force == pytest.approx(expected, rel=0.03)
        # towards the pitch maximum: cyclic1 is the excess at +y, cyclic2 at +z
        direction = math.atan2(raked.force_z, raked.force_y)
        assert direction == pytest.approx(math.atan2(cyclic2, cyclic1), abs=1e-6)


def test_rake_side_force_grows_with_the_sine_of_the_rake() -> None:
    five = loads.revolution_averaged(_rotor(5.0), OMEGA, 0.0, 0.0, 5.0, 0.0)
    ten = loads.revolution_averaged(_rotor(10.0), OMEGA, 0.0, 0.0, 5.0, 0.0)
    ratio = math.sin(math.radians(10.0)) / math.sin(math.radians(5.0))
    assert ten.force_y / five.force_y == pytest.approx(ratio, rel=0.01)


def test_rake_tilts_the_axial_thrust_by_its_cosine_and_leaves_the_torque() -> None:
    plain = loads.revolution_averaged(_rotor(0.0), OMEGA, 0.5, 20.0, 0.0, 0.0)
    raked = loads.revolution_averaged(_rotor(10.0), OMEGA, 0.5, 20.0, 0.0, 0.0)
    assert raked.thrust == pytest.approx(plain.thrust * math.cos(math.radians(10.0)), rel=1e-9)
    assert raked.torque == pytest.approx(plain.torque, rel=1e-12)
    assert math.hypot(raked.force_y, raked.force_z) < 1e-9    # axisymmetric: no side force


def test_propeller_model_takes_rake_in_degrees_and_refuses_too_much() -> None:
    model = Propeller(rake=10.0, collective=0.0, cyclic1=5.0, omega=OMEGA)
    model.initialize(0.0)
    direct = loads.revolution_averaged(_rotor(10.0), OMEGA, 0.0, 0.0, 5.0, 0.0)
    assert model.force_y_mean == pytest.approx(direct.force_y, rel=1e-9)
    with pytest.raises(ModelError, match=r"rake = 40 deg must lie within ±30 deg"):
        Propeller(rake=40.0).initialize(0.0)
