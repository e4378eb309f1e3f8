"""Swash-plate linkage physics: paper eq. 1–19 and Table 1, against closed forms and the paper's
published numbers."""

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from ccpp_cosim.linkage import feedback, geometry, kinematics, polynomial, settings
from ccpp_cosim.linkage.actuator import INCH_PER_PULSE, PULSES_PER_INCH, pulses_from_inches
from ccpp_cosim.linkage.blades import blade_azimuths, blade_pitches
from ccpp_cosim.model import ModelError

def grid(n_coll=7, n_cyc=9):
    return list(itertools.product(np.linspace(-29, 29, n_coll), np.linspace(-20, 20, n_cyc),
                                  np.linspace(-20, 20, n_cyc)))


def neutral():
    return kinematics.inverse(0.0, 0.0, 0.0)


# --- eq. 2–10 -------------------------------------------------------------------------------------

def test_percentage_constants_eq_2_to_5():
    # eq. 3 prints 3.44838 %/deg; 200/58 = 3.44828 (a transposed digit in the paper): the
    # definition ±29° ↔ ±100 % (eq. 2) decides.
    assert settings.K_COLL * 29.0 == pytest.approx(100.0)
    assert settings.K_COLL == pytest.approx(3.44838, abs=1.5e-4)
    assert settings.K_CYC == 5.0                                     # eq. 4, 5
    assert settings.percentages(29.0, 20.0, -20.0) == pytest.approx((100.0, 100.0, -100.0))
    assert settings.percentages(-29.0, -20.0, 20.0) == pytest.approx((-100.0, -100.0, 100.0))


def test_eq_8_and_10_on_the_axes_and_as_limits_of_eq_7_and_9():
    a, b, c = settings.normalised_inputs(10.0, 0.0, -12.0)
    assert (a, b, c) == pytest.approx((10 * 200 / 58 / 100, -0.6, 0.0))   # eq. 6, 8, 10
    a, b, c = settings.normalised_inputs(0.0, 8.0, 0.0)
    assert (b, c) == pytest.approx((0.0, 0.4))
    for sign in (1.0, -1.0):             # eq. 7/9 tend to eq. 8/10 from both sides of each axis
        assert settings.normalised_inputs(0.0, sign * 1e-9, -12.0)[1:] == pytest.approx(
            (-0.6, 0.0), abs=1e-9)
        assert settings.normalised_inputs(0.0, 8.0, sign * 1e-9)[1:] == pytest.approx(
            (0.0, 0.4), abs=1e-9)


def test_eq_7_and_9_first_quadrant_as_printed():
    x, y = 12.0 * 5, 7.0 * 5                                         # percentages
    b_paper = y * math.sin(math.atan(y / x)) / 100
    c_paper = x * math.cos(math.atan(y / x)) / 100
    assert settings.normalised_inputs(0.0, 12.0, 7.0)[1:] == pytest.approx((b_paper, c_paper))
    # equal cyclic inputs C give b = c = C/sqrt(2)
    assert settings.normalised_inputs(0.0, 20.0, 20.0)[1:] == pytest.approx(
        (1 / math.sqrt(2), 1 / math.sqrt(2)))


@pytest.mark.parametrize("s1, s2", [(1, 1), (-1, 1), (-1, -1), (1, -1)])
def test_signs_in_all_four_cyclic_quadrants(s1, s2):
    cyc1, cyc2 = 15.0 * s1, 15.0 * s2
    _, b, c = settings.normalised_inputs(0.0, cyc1, cyc2)
    assert np.sign(b) == s2 and np.sign(c) == s1
    # Displacements move as a tilted rigid plate: actuator j at azimuth phi_j moves with
    # cos(phi_j - psi), psi the direction of the cyclic input (45° diagonals: same direction).
    psi = math.atan2(cyc2, cyc1)
    delta = kinematics.inverse(0.0, cyc1, cyc2) - neutral()
    for j, phi in enumerate(geometry.ACTUATOR_AZIMUTHS_RAD):
        assert np.sign(delta[j]) == np.sign(math.cos(phi - psi))
    # blade 1 at psi = 0 carries collective + cyclic 1, blade 2 at 90° collective + cyclic 2
    pitches = blade_pitches(0.0, math.radians(cyc1), math.radians(cyc2), 0.0)
    assert np.sign(pitches[0]) == s1 and np.sign(pitches[1]) == s2
    # forward recovers the quadrant
    back = kinematics.forward(kinematics.inverse(0.0, cyc1, cyc2))
    assert np.sign(back[1]) == s1 and np.sign(back[2]) == s2


def test_settings_from_normalised_inverts_eq_6_to_10():
    for s in grid(5, 9):
        assert settings.settings_from_normalised(*settings.normalised_inputs(*s)) == \
            pytest.approx(s, abs=1e-12)


# --- Table 1 polynomials ------------------------------------------------------------------------

# Table 1 as printed in the paper's appendix, column by column (p_j0, p_j1, ...), typed from the
# paper and not from the code: any digit the code's table gets wrong fails below.
PAPER_TABLE_1 = {
    1: """-0.000059371 -0.268200000 -0.001200000 0.347129630 -0.005824407 0.001195201
          -0.003942054 0.032803922 0.005392157 0.065587464 -0.038000000 -0.118492308""",
    2: """-0.000513070 -0.268044444 -0.300481481 -0.173296296 -0.006598452 -0.006716099
          0.005323117 -0.028352941 -0.016411765 0.001509804 -0.056289459 -0.033406268
          0.032882051 0.019374359 0.058512821 0.101774359""",
    3: """-0.003414267 -0.269644444 0.300796296 -0.173648148 -0.002267316 -0.005483003
          -0.011051630 0.028588235 -0.016254902 -0.005352941 0.058565242 -0.032764672
          -0.033989744 0.019210256 0.059825641 -0.102635897""",
}
SEEDS = Path(__file__).resolve().parents[2] / "shared" / "seeds"
SEED_PAPER = next(iter(sorted(SEEDS.glob("000_*.txt"))), None)


def paper_coefficients(j: int) -> list[float]:
    return [float(word) for word in PAPER_TABLE_1[j].split()]


def test_table_1_coefficients_are_the_papers_digit_for_digit():
    for j in (1, 2, 3):
        assert list(polynomial.TABLE_1[j - 1]) == paper_coefficients(j)


@pytest.mark.skipif(SEED_PAPER is None, reason="the seed paper (../shared/seeds) is not beside this clone")
def test_table_1_transcription_is_the_seed_papers_appendix():
    text = SEED_PAPER.read_text(encoding="utf-8")
    table = text[text.index("Table 1 Numerical values"):text.index("Table 2 The parameters")]
    rows = [line.split() for line in table.splitlines()
            if line.strip() and all(w.lstrip("-").replace(".", "", 1).isdigit() for w in line.split())]
    assert len(rows) == 16
    columns = {1: [float(r[0]) for r in rows[:12]], 2: [float(r[1]) for r in rows[:12]]
               + [float(r[0]) for r in rows[12:]], 3: [float(r[2]) for r in rows[:12]]
               + [float(r[1]) for r in rows[12:]]}
    for j in (1, 2, 3):
        assert columns[j] == paper_coefficients(j)


def eq_12_13(p: list[float], a: float, b: float, c: float) -> float:
    """Eq. 12/13 written out term by term, as printed."""
    return (p[0] + p[1] * a + p[2] * b + p[3] * c + p[4] * a**2 + p[5] * b**2 + p[6] * c**2
            + p[7] * a * b + p[8] * a * c + p[9] * b * c + p[10] * b**3 + p[11] * c**3
            + p[12] * a**2 * b + p[13] * a**2 * c + p[14] * b**2 * c + p[15] * b * c**2)


def eq_11_as_decided(p: list[float], a: float, b: float, c: float) -> float:
    """Eq. 11 with the term mapping polynomial.py decides (its ac² dropped, the last read b²c)."""
    return (p[0] + p[1] * a + p[2] * b + p[3] * c + p[4] * a**2 + p[5] * b**2 + p[6] * c**2
            + p[7] * a * c + p[8] * b * c + p[9] * c**3 + p[10] * a**2 * c + p[11] * b**2 * c)


def test_displacements_are_eq_11_to_13_with_the_papers_coefficients():
    rng = np.random.default_rng(11)
    for a, b, c in rng.uniform(-1.0, 1.0, size=(200, 3)):
        expected = (eq_11_as_decided(paper_coefficients(1), a, b, c),
                    eq_12_13(paper_coefficients(2), a, b, c), eq_12_13(paper_coefficients(3), a, b, c))
        assert polynomial.displacement_values(a, b, c) == pytest.approx(expected, rel=1e-13, abs=1e-15)


def test_compiled_displacements_and_jacobian_are_eq_11_to_13_and_their_derivatives():
    coefficients, exponents = polynomial.term_arrays()
    values, rows = np.empty(3), np.empty((3, 3))
    literal = (lambda x: eq_11_as_decided(paper_coefficients(1), *x),
               lambda x: eq_12_13(paper_coefficients(2), *x), lambda x: eq_12_13(paper_coefficients(3), *x))
    rng = np.random.default_rng(13)
    h = 1e-6
    for x in rng.uniform(-1.0, 1.0, size=(50, 3)):
        polynomial.values_into(*x, coefficients, exponents, values)
        polynomial.jacobian_into(*x, coefficients, exponents, rows)
        assert values == pytest.approx([f(x) for f in literal], rel=1e-13, abs=1e-15)
        central = [[(f(x + h * e) - f(x - h * e)) / (2 * h) for e in np.eye(3)] for f in literal]
        assert rows == pytest.approx(np.array(central), abs=1e-8)
        assert np.array(polynomial.jacobian_rows(*x)) == pytest.approx(rows, rel=1e-13, abs=1e-15)


def test_collective_alone_moves_all_three_actuators_alike():
    for coll in np.linspace(-29, 29, 13):
        delta = kinematics.inverse(coll, 0.0, 0.0) - neutral()
        assert np.all(np.sign(delta) == -np.sign(coll))   # p_j1 < 0: positive pitch retracts
        # alike within 3 %: the scatter of Table 1's p_j1 (0.6 %) and p_j4 (1.6 % at full a)
        assert np.ptp(delta) <= 0.03 * np.max(np.abs(delta)) + 1e-12


def test_actuators_2_and_3_mirror_under_cyclic2_sign_change():
    stroke = np.ptp([kinematics.inverse(*s) for s in grid(3, 5)])
    for coll, cyc1, cyc2 in grid(5, 7):
        l_plus = kinematics.inverse(coll, cyc1, cyc2)
        l_minus = kinematics.inverse(coll, cyc1, -cyc2)
        assert l_plus[1] == pytest.approx(l_minus[2], abs=0.03 * stroke)
        assert l_plus[0] == pytest.approx(l_minus[0], abs=0.01 * stroke)   # on the mirror axis


def _rotated_fit(j: int, phi: float) -> dict:
    """Least-squares cubic of actuator j's polynomial seen from actuator 1 (rotated by phi)."""
    rng = np.random.default_rng(3)
    points = rng.uniform(-1, 1, (600, 3))
    monomials = [(i, k, m) for i in range(4) for k in range(4) for m in range(4) if i + k + m <= 3]
    rows, values = [], []
    for a, b, c in points:
        r, psi = math.hypot(b, c), math.atan2(b, c)
        bb, cc = r * math.sin(psi + phi), r * math.cos(psi + phi)
        values.append(sum(p * a ** i * bb ** k * cc ** m for p, (i, k, m) in polynomial.POLYNOMIALS[j]))
        rows.append([a ** i * b ** k * c ** m for i, k, m in monomials])
    coef = np.linalg.lstsq(np.array(rows), np.array(values), rcond=None)[0]
    return dict(zip(monomials, coef))


def test_actuator_1_term_mapping_matches_the_rotated_actuators_2_and_3():
    table = dict(zip(polynomial.TERMS_1, polynomial.TABLE_1[0]))
    for j, phi in ((1, -2 * math.pi / 3), (2, 2 * math.pi / 3)):
        predicted = _rotated_fit(j, phi)
        for term in ((1, 0, 0), (0, 0, 1), (1, 0, 1), (2, 0, 1)):    # a, c, ac (p17), a²c (p110)
            assert table[term] == pytest.approx(predicted[term], abs=2e-3)
    odd_in_b = [p for p, (i, k, m) in polynomial.POLYNOMIALS[0] if k % 2]
    assert max(abs(p) for p in odd_in_b) < 0.02 * polynomial.TABLE_1[0][3]


def test_rigid_swash_plate_predicts_the_linear_terms_and_bounds_the_polynomial():
    plate = geometry.RigidSwashPlate()
    _, matrix = polynomial.linear_part()
    h = 1e-6
    for k, unit in enumerate(np.eye(3)):                # finite differences at the neutral point
        scale = (1 / settings.K_COLL, 1 / settings.K_CYC, 1 / settings.K_CYC)
        s_plus = [100 * unit[0] * scale[0] * h, 100 * unit[2] * scale[1] * h, 100 * unit[1] * scale[2] * h]
        column = plate.displacements(*s_plus) / h
        assert column == pytest.approx(matrix[:, k], abs=0.015 * 0.347)
    stroke = np.ptp([kinematics.inverse(*s) for s in grid(3, 5)])
    disagreement = max(np.max(np.abs(kinematics.inverse(*s) - plate.displacements(*s)))
                       for s in grid(9, 11))
    assert disagreement < 0.10 * stroke                 # acceptance: within 10 % of the stroke
    collective_only = max(np.max(np.abs(kinematics.inverse(c, 0, 0) - plate.displacements(c, 0, 0)))
                          for c in np.linspace(-29, 29, 15))
    assert collective_only < 0.02 * stroke


def test_jacobian_matches_finite_differences_and_is_regular_over_the_range():
    rng = np.random.default_rng(5)
    for s in rng.uniform([-29, -20, -20], [29, 20, 20], (20, 3)):
        x = np.array(settings.normalised_inputs(*s))
        jac = polynomial.jacobian(*x)
        for k in range(3):
            dx = np.zeros(3)
            dx[k] = 1e-6
            fd = (polynomial.displacements(*(x + dx)) - polynomial.displacements(*(x - dx))) / 2e-6
            assert jac[:, k] == pytest.approx(fd, abs=1e-8)
    dets = [np.linalg.det(polynomial.jacobian(*settings.normalised_inputs(*s))) for s in grid(7, 9)]
    assert max(dets) < 0 and min(dets) < 0          # one sign: no fold inside the range


# --- forward kinematics -------------------------------------------------------------------------

def test_round_trip_to_1e_minus_6_deg_over_the_whole_range():
    rng = np.random.default_rng(11)
    cases = grid(7, 9) + [tuple(s) for s in rng.uniform([-29, -20, -20], [29, 20, 20], (300, 3))]
    cases += [(29.0, -20.0, 0.0), (0.0, 1e-7, 20.0), (-29.0, 20.0, -20.0)]
    worst = max(np.max(np.abs(np.array(kinematics.forward(kinematics.inverse(*s))) - s))
                for s in cases)
    assert worst < 1e-6


def test_forward_reports_unreachable_displacements():
    assert issubclass(kinematics.UnreachableError, ModelError)
    beyond = kinematics.inverse(29.0, 0.0, 0.0) - 0.05     # further retracted: > 29° collective
    with pytest.raises(kinematics.UnreachableError, match="outside the linkage's range"):
        kinematics.forward(beyond)
    with pytest.raises(kinematics.UnreachableError):
        kinematics.forward([0.65, -0.75, 0.65])              # no root near the linear solution
    with pytest.raises(kinematics.UnreachableError, match="nan"):
        kinematics.forward([0.0, float("nan"), 0.0])
    with pytest.raises(kinematics.UnreachableError):
        kinematics.forward([0.0, 0.0])
    with pytest.raises(ModelError, match="cyclic1_deg"):
        kinematics.inverse(0.0, float("inf"), 0.0)


# --- pulses, potentiometers, DAQ ----------------------------------------------------------------

def test_pulses_eq_14():
    assert PULSES_PER_INCH == 3200
    assert INCH_PER_PULSE == pytest.approx(3.125e-4)
    assert pulses_from_inches(1.0) == 3200 and pulses_from_inches(-0.5) == -1600


def test_daq_step_equals_eq_18_and_19():
    assert feedback.daq_step() == pytest.approx(0.000152588, abs=5e-10)         # eq. 18
    # eq. 19 as printed, to its last digit (the paper's mm value is its rounded inch value × 25.4)
    assert feedback.INCH_PER_VOLT * feedback.daq_step() == pytest.approx(0.000035996, abs=1e-9)
    assert feedback.INCH_PER_VOLT * feedback.daq_step() * 25.4 == pytest.approx(0.0009142984,
                                                                                abs=2.54e-8)
    v = 3.3
    q = [feedback.quantise(v + k * feedback.daq_step()) for k in range(5)]
    assert np.diff(q) == pytest.approx([feedback.daq_step()] * 4, rel=1e-9)
    step_in = [feedback.displacement_from_voltage(x) for x in q]
    assert np.diff(step_in) == pytest.approx([0.000035996] * 4, abs=1e-9)       # eq. 19
    assert abs(feedback.quantise(v) - v) <= feedback.daq_step() / 2
    assert feedback.quantise(-1.0) == 0.0
    assert feedback.quantise(12.0) == pytest.approx(10.0 - feedback.daq_step())


def test_potentiometer_eq_15_to_17():
    # absolute extension = 0.2359 in/V · Va; displacement from neutral adds the neutral offset
    for x in (-0.6, 0.0, 0.5):
        v = feedback.pot_voltage(x)
        assert feedback.INCH_PER_VOLT * v == pytest.approx(x + feedback.NEUTRAL_IN)
        assert feedback.displacement_from_voltage(v) == pytest.approx(x)
    assert feedback.pot_voltage(0.0) == pytest.approx(5.0)
    stroke = [kinematics.inverse(*s) for s in grid(5, 7)]
    voltages = [feedback.pot_voltage(x) for x in np.ravel(stroke)]
    assert 0.0 < min(voltages) and max(voltages) < feedback.DAQ_RANGE_V


# --- eq. 1 --------------------------------------------------------------------------------------

def test_blade_pitch_eq_1_over_the_revolution():
    coll, c1, c2 = np.radians([29.0, -20.0, 0.0])
    assert blade_azimuths(0.0) == pytest.approx([0, math.pi / 2, math.pi, 3 * math.pi / 2])
    p = blade_pitches(coll, c1, 0.3, 0.0)
    assert p == pytest.approx([coll + c1, coll + 0.3, coll - c1, coll - 0.3])
    for shaft in np.linspace(0, 2 * math.pi, 17):
        p = blade_pitches(coll, c1, c2, shaft)
        assert np.mean(p) == pytest.approx(coll)           # cyclic parts cancel over 4 blades
        assert p[0] == pytest.approx(coll + c1 * math.cos(shaft))


def test_pulse_count_does_not_depend_on_last_bit_step_differences() -> None:
    """Hosts step with t_k - t_(k-1) (fmpy, libcosim) or with a fixed dt (ecos): the step sizes
    differ in the last bit, the pulses must not."""
    from ccpp_cosim.linkage.actuator import StepperActuator

    times = np.arange(0, 1001) * 1e-3
    by_difference = StepperActuator(0, -10_000, 10_000, 3200.0)
    by_fixed_step = StepperActuator(0, -10_000, 10_000, 3200.0)
    for k in range(1000):
        by_difference.drive(2000.0, 1, times[k + 1] - times[k])
        by_fixed_step.drive(2000.0, 1, 1e-3)
        assert by_difference.position == by_fixed_step.position == 2 * (k + 1)
