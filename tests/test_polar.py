"""The Reynolds-dependent NACA 0009 polar (NeuralFoil table, ccpp_cosim/propeller/data/) and the
thesis Table 3.5 comparison regenerated with both section polars (scripts/propeller_table35.py).

Truth used: the table's physics against closed forms (a symmetric section's odd lift and even
drag; thin-airfoil theory's lift slope 2π at high Re; minimum drag between the Blasius laminar
and the turbulent flat plate's skin friction, both sides); the comparison against the thesis's
published measurements (ccpp_cosim/propeller/thesis_table.py), reported as it comes out."""

from __future__ import annotations

import importlib.util
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ccpp_cosim.propeller import geometry, loads
from ccpp_cosim.propeller.airfoil import NEURALFOIL_TABLE, neuralfoil_naca0009, read_polar_table
from ccpp_cosim.propeller.model import Propeller
from ccpp_cosim.propeller.thesis_table import LIFT_N, RPM

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import propeller_table35  # noqa: E402


def _slope(re: float) -> float:
    polar = neuralfoil_naca0009()
    alpha = np.radians(np.linspace(-3.0, 3.0, 7))
    cl, _ = polar.coefficients(alpha, re, 0.0)
    return float(np.polyfit(alpha, cl, 1)[0])


def test_symmetric_section_has_odd_lift_and_even_drag() -> None:
    polar = neuralfoil_naca0009()
    alpha = np.radians([0.5, 3.0, 7.5, 14.0, 24.0, 40.0, 80.0])
    for re in (2e4, 1e5, 6e5):
        cl_up, cd_up = polar.coefficients(alpha, re, 0.0)
        cl_down, cd_down = polar.coefficients(-alpha, re, 0.0)
        np.testing.assert_allclose(cl_down, -cl_up, rtol=0, atol=1e-12)
        np.testing.assert_allclose(cd_down, cd_up, rtol=0, atol=1e-12)


def test_lift_slope_is_thin_airfoil_theory_at_high_reynolds_number() -> None:
    assert 0.9 * 2 * math.pi < _slope(1e6) < 1.1 * 2 * math.pi
    assert _slope(1e6) > _slope(2e4)          # the laminar bubble of a thin section at low Re


def test_minimum_drag_lies_between_the_flat_plate_skin_frictions() -> None:
    polar = neuralfoil_naca0009()
    for re in (1e4, 3e4, 1e5, 3e5, 1e6, 2e6):
        _, cd0 = polar.coefficients(0.0, re, 0.0)
        laminar = 2 * 1.328 / math.sqrt(re)          # Blasius, both sides
        turbulent = 2 * 0.074 / re ** 0.2            # Prandtl's 1/7-power law, both sides
        assert laminar < cd0 < max(1.5 * laminar, 1.3 * turbulent)
    drags = [float(polar.coefficients(0.0, re, 0.0)[1]) for re in (1e4, 1e5, 1e6)]
    assert drags == sorted(drags, reverse=True)


def test_stall_and_the_extension_beyond_the_table_are_continuous() -> None:
    polar = neuralfoil_naca0009()
    edge = math.radians(25.0)
    for re in (3e4, 1e5):
        inside = polar.coefficients(edge - 1e-9, re, 0.0)
        outside = polar.coefficients(edge + 1e-9, re, 0.0)
        assert inside[0] == pytest.approx(outside[0], abs=1e-6)
        assert inside[1] == pytest.approx(outside[1], abs=1e-6)
        broadside = polar.coefficients(math.radians(90.0) - 1e-9, re, 0.0)
        assert abs(broadside[0]) < 1e-6 and broadside[1] == pytest.approx(2.0, abs=1e-6)
    # at the bench's Re ~ 1e5 the section stalls near 8-9 deg with CLmax ~ 0.8
    alpha = np.radians(np.arange(0.0, 16.0, 1.0))
    cl, _ = polar.coefficients(alpha, 1e5, 0.0)
    assert 7.0 <= math.degrees(alpha[int(np.argmax(cl))]) <= 10.0
    assert 0.7 < cl.max() < 0.95


def test_propeller_model_selects_the_table_polar() -> None:
    model = Propeller(rotor=1, airfoil=3, collective=10.0, omega=5000 * math.pi / 30)
    model.initialize(0.0)
    rotor = geometry.thesis_bench().with_changes(airfoil=neuralfoil_naca0009())
    direct = loads.revolution_averaged(rotor, 5000 * math.pi / 30, 0.0, 10.0, 0.0, 0.0)
    assert model.thrust_mean == pytest.approx(direct.thrust, rel=1e-12)
    default = Propeller(rotor=1, collective=10.0, omega=5000 * math.pi / 30)
    default.initialize(0.0)
    assert default.thrust_mean != pytest.approx(model.thrust_mean, rel=0.05)


def test_table35_comparison_with_both_polars_as_it_stands() -> None:
    computed = propeller_table35.comparison()
    qprop, table = computed["Table 3.3 (QPROP)"], computed["NeuralFoil NACA 0009"]
    measured_plateau = LIFT_N[:, 4] / LIFT_N[:, 3]
    assert np.all(np.abs(measured_plateau - 1.0) < 0.02)
    # Table 3.3's section (CLmax 0.7, no Re effect on lift) does not stall between 15 and 20 deg
    assert np.all(qprop[:, 4] / qprop[:, 3] > 1.3)
    # NeuralFoil's polar does, as measured, from 2000 rpm on (Re ~ 3e4 and above)
    assert np.all(np.abs(table[RPM >= 2000, 4] / table[RPM >= 2000, 3] - 1.0) < 0.06)
    # ...but neither gives the measured size: both lift more, NeuralFoil's steeper lift slope
    # (about 2π against Table 3.3's 2.87/rad) more so, and neither the rpm^1.65 growth
    ratio_qprop, ratio_table = qprop[:, 1:] / LIFT_N[:, 1:], table[:, 1:] / LIFT_N[:, 1:]
    assert 0.9 < ratio_qprop.min() and ratio_qprop.max() < 2.7
    assert 0.95 < ratio_table.min() and ratio_table.max() < 4.5
    assert np.median(ratio_table) > np.median(ratio_qprop)
    for name, thrust in (("qprop", qprop), ("table", table)):
        exponents = propeller_table35.rpm_exponent(thrust)[1:]
        assert np.all(exponents > 1.95), name
    assert np.all(propeller_table35.rpm_exponent(LIFT_N)[1:] < 1.7)


def test_comparison_script_writes_both_polars(tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "propeller_table35.py"),
                           str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "computed (Table 3.3 (QPROP))" in done.stdout
    assert "computed (NeuralFoil NACA 0009)" in done.stdout
    assert (tmp_path / "propeller_table35.png").stat().st_size > 10_000


def test_shipped_table_is_what_the_script_generates(tmp_path: Path) -> None:
    if importlib.util.find_spec("neuralfoil") is None:
        pytest.skip("neuralfoil is not installed (pip install -e '.[polars]')")
    sys.path.insert(0, str(ROOT / "scripts"))
    import naca0009_polar

    fresh = read_polar_table(naca0009_polar.write_table(tmp_path / "polar.csv", "xlarge"), "new")
    shipped = read_polar_table(NEURALFOIL_TABLE, "shipped")
    np.testing.assert_allclose(fresh.cl, shipped.cl, atol=2e-6)
    np.testing.assert_allclose(fresh.cd, shipped.cd, atol=2e-6)


def test_bad_table_is_one_message(tmp_path: Path) -> None:
    from ccpp_cosim.model import ModelError

    bad = tmp_path / "bad.csv"
    bad.write_text("# x\nlog10_re,alpha_deg,cl,cd,confidence\n5.0,0,0,0.01,1\n5.0,1,0.1,0.01,1\n"
                   "5.1,0,0,0.01,1\n", encoding="utf-8")
    with pytest.raises(ModelError, match="not a full grid"):
        read_polar_table(bad, "bad")
    with pytest.raises(ModelError, match="cannot read"):
        read_polar_table(tmp_path / "missing.csv", "missing")


def test_the_fmu_reads_the_shipped_table_without_the_tool() -> None:
    """The propeller FMU (its bundled package, the table in it) at airfoil = 3 and 10° rake,
    towed by the open-water rig, against the loads called directly."""
    from ccpp_cosim import api

    values = {"propeller.airfoil": 3, "propeller.rake": 10.0, "rig.collective": 0.0,
              "rig.cyclic_amplitude": 5.0, "rig.advance_ratio": 0.0}
    results = api.run("open-water", values, mode="fmu")
    rotor = geometry.underwater_ccpp().with_changes(airfoil=neuralfoil_naca0009(),
                                                    rake=math.radians(10.0))
    direct = loads.revolution_averaged(rotor, 20 * math.pi, 0.0, 0.0, 5.0, 0.0)
    assert results["propeller.force_y_mean"][-1] == pytest.approx(direct.force_y, rel=1e-9)
    assert results["propeller.moment_z_mean"][-1] == pytest.approx(direct.moment_z, rel=1e-9)
