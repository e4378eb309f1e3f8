"""Open-water test of the underwater CCPP (ccpp_cosim.propeller.open_water, systems/open-water,
examples/sweeps/open-water.toml): ITTC's coefficients against independent truth.

- K_T at J = 0 against the bollard run of the closed loop (motor, linkage, controller), reduced
  here by hand from its recorded thrust and speed;
- η₀ against T·V/(Q·ω) from the recorded signals;
- every point of the chart under momentum theory's ideal efficiency 2/(1 + √(1 + C_T)),
  C_T = 8 K_T/(π J²) (actuator disc: no propeller can beat it), FM ≤ 1 at J = 0 and FM as its
  closed form in K_T and K_Q;
- similarity: at fixed J the coefficients do not depend on n (Reynolds aside);
- the dynamometer's constant-power mode lands on the fixed-rpm curve;
- the sweep's chart table is the sweep table's points.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ccpp_cosim.master import load_system, read_results, run_system
from ccpp_cosim.master.errors import SimulationError
from ccpp_cosim.master.spec import apply_values
from ccpp_cosim.sweep import load_sweep, parse_sweep, read_table, run_sweep
from ccpp_cosim.sweep.open_water_chart import chart_axes, curves
from ccpp_cosim.sweep.plots import plot_sweep
from ccpp_cosim.systems import resolve

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "examples" / "sweeps" / "open-water.toml"
RHO = 1025.9        # sea water, ccpp_cosim.propeller.medium.sea_water
D = 0.25            # the underwater CCPP preset's diameter


def _open_water(tmp_path: Path, name: str, **values: float) -> dict[str, np.ndarray]:
    system = apply_values(load_system(resolve("open-water")),
                          {f"rig.{k}": v for k, v in values.items()})
    result = run_system(system, tmp_path / name, mode="in-process")
    return read_results(result.csv)[0]


def _final(columns: dict[str, np.ndarray], name: str) -> float:
    return float(columns[name][-1])


def test_kt_at_zero_advance_matches_the_bollard_run_of_the_closed_loop(tmp_path: Path) -> None:
    # The default closed loop in bollard at 600 rpm and 20 deg collective, no cyclic: thrust and
    # speed as recorded, reduced by hand over the settled last 0.8 s.
    system = apply_values(load_system(resolve("ccpp")), {
        "controller.speed_setpoint_rpm@0": 600.0, "controller.cyclic1_cmd@1": 0.0})
    system = system.with_changes(outputs=system.outputs + ("propeller.torque_mean",), plots=())
    columns, _ = read_results(run_system(system, tmp_path / "bollard", mode="in-process").csv)
    late = columns["time"] >= 2.2
    n = columns["bldc.speed_rpm"][late] / 60.0
    thrust = columns["propeller.thrust_mean"][late]
    torque = columns["propeller.torque_mean"][late]
    kt_bollard = float(np.mean(thrust / (RHO * n ** 2 * D ** 4)))
    kq_bollard = float(np.mean(torque / (RHO * n ** 2 * D ** 5)))
    reached = float(columns["linkage.collective"][-1])   # the linkage's quantised setting
    assert abs(reached - 20.0) < 0.2

    towed = _open_water(tmp_path, "towed", rpm=600.0, advance_ratio=0.0, collective=reached)
    # Same collective and J = 0: the closed loop's speed ripple (±4 rpm) moves each sample's
    # Reynolds number a little, and that is all that differs (measured: 3e-8).
    assert _final(towed, "rig.KT") == pytest.approx(kt_bollard, rel=1e-4)
    assert _final(towed, "rig.KQ") == pytest.approx(kq_bollard, rel=1e-4)


def test_efficiency_is_thrust_power_over_shaft_power_of_the_recorded_signals(
        tmp_path: Path) -> None:
    for j, collective in ((0.3, 15.0), (0.6, 25.0), (0.9, 29.0)):
        run = _open_water(tmp_path, f"j{j}", advance_ratio=j, collective=collective)
        thrust = _final(run, "propeller.thrust_mean")
        torque = _final(run, "propeller.torque_mean")
        v = _final(run, "rig.v_axial")
        omega = _final(run, "rig.omega")
        assert v == pytest.approx(j * (600.0 / 60.0) * D, rel=1e-12)     # V_A = J n D
        assert _final(run, "rig.eta0") == pytest.approx(thrust * v / (torque * omega), rel=1e-9)
        assert _final(run, "rig.KT") == pytest.approx(thrust / (RHO * 10.0 ** 2 * D ** 4),
                                                     rel=1e-12)
        assert 0.2 < _final(run, "rig.eta0") < 1.0


def test_coefficients_are_independent_of_shaft_speed_at_fixed_advance_ratio(
        tmp_path: Path) -> None:
    slow = _open_water(tmp_path, "slow", rpm=300.0, advance_ratio=0.4, collective=20.0)
    fast = _open_water(tmp_path, "fast", rpm=1200.0, advance_ratio=0.4, collective=20.0)
    # Thrust grows 16x for 4x the speed; the coefficients move only by the section drag's
    # Reynolds factor (CD ~ Re^-0.5, so half the profile drag at 4x Re): little of the thrust,
    # more of the torque, and never more than the factor itself (the lift's share is fixed).
    assert _final(fast, "propeller.thrust_mean") / _final(slow, "propeller.thrust_mean") == \
        pytest.approx(16.0, rel=0.03)
    assert _final(fast, "rig.KT") == pytest.approx(_final(slow, "rig.KT"), rel=0.02)
    assert 0.5 < _final(fast, "rig.KQ") / _final(slow, "rig.KQ") < 0.97


def test_constant_power_dynamometer_lands_on_the_fixed_speed_curve(tmp_path: Path) -> None:
    held = _open_water(tmp_path, "power", rpm=400.0, advance_ratio=0.3, collective=20.0,
                       shaft_power=250.0)
    assert _final(held, "rig.shaft_power_out") == pytest.approx(250.0, rel=1e-6)
    rpm = _final(held, "rig.n_rpm")
    fixed = _open_water(tmp_path, "fixed", rpm=rpm, advance_ratio=0.3, collective=20.0)
    assert _final(held, "propeller.thrust_mean") == \
        pytest.approx(_final(fixed, "propeller.thrust_mean"), rel=1e-6)


def test_bad_rig_parameter_is_one_message(tmp_path: Path) -> None:
    with pytest.raises(Exception) as caught:
        _open_water(tmp_path, "bad", rpm=0.0)
    message = str(caught.value)
    assert "rpm" in message and "positive" in message and "\n" not in message.strip()


@pytest.fixture(scope="module")
def chart_sweep(tmp_path_factory: pytest.TempPathFactory) -> tuple[object, Path]:
    """The example sweep on a coarser grid (J 0…1.3 by 0.1, three settings), one worker."""
    import tomllib

    data = tomllib.loads(SWEEP.read_text(encoding="utf-8"))
    data["parameters"]["rig.advance_ratio"] = {"start": 0.0, "stop": 1.3, "num": 14}
    data["parameters"]["rig.collective"] = [10.0, 20.0, 29.0]
    spec = parse_sweep(data, SWEEP)
    out = tmp_path_factory.mktemp("open_water_sweep")
    result = run_sweep(spec, out, n_workers=1, progress=False)
    assert result.failed == 0
    return spec, result.table


def test_the_example_sweep_file_is_an_open_water_test() -> None:
    spec = load_sweep(SWEEP)
    assert chart_axes(spec) is not None
    assert len(spec.runs()) == 31 * 6


def test_chart_points_stay_below_the_momentum_theory_ideal_efficiency(chart_sweep) -> None:
    spec, table = chart_sweep
    columns = read_table(table)
    j, kt, kq, eta = (columns[k] for k in ("rig.advance_ratio", "KT", "KQ", "eta0"))
    thrusting = (kt > 0) & (j > 0)
    assert thrusting.sum() >= 15
    c_t = 8.0 * kt[thrusting] / (math.pi * j[thrusting] ** 2)
    ideal = 2.0 / (1.0 + np.sqrt(1.0 + c_t))
    assert np.all(eta[thrusting] < ideal)
    assert np.all(eta[thrusting] > 0.0)
    # ...and not absurdly far below it near the design point of a moderate pitch
    assert np.max(eta[thrusting] / ideal) > 0.7
    # J = 0: FM below the actuator disc's 1, and equal to its closed form in K_T, K_Q
    bollard = j == 0
    fm = columns["FM"][bollard]
    assert np.all((fm > 0) & (fm < 1))
    closed_form = kt[bollard] ** 1.5 / (2 * math.pi * kq[bollard]) * math.sqrt(2 / math.pi)
    assert fm == pytest.approx(closed_form, rel=1e-9)


def test_chart_and_its_table_are_written_from_the_sweep_table(chart_sweep) -> None:
    spec, table = chart_sweep
    pngs = plot_sweep(spec, table, table.parent)
    names = {p.name for p in pngs}
    assert {"open-water-chart.png", "open-water-chart.md"} <= names
    chart = curves(read_table(table), "rig.advance_ratio", "rig.collective",
                   chart_axes(spec)[2])
    assert [c.setting for c in chart] == [10.0, 20.0, 29.0]
    text = (table.parent / "open-water-chart.md").read_text(encoding="utf-8")
    for curve in chart:
        assert f"| {curve.setting:g} | {curve.KT[0]:.4g} |" in text
        # K_T falls with J through zero (past the stall of 29 deg at J < 0.2)
        assert np.all(np.diff(curve.KT[curve.J >= 0.2]) < 0)
    zero_thrust = [c.zero_thrust_J() for c in chart]
    assert zero_thrust == sorted(zero_thrust) and zero_thrust[0] > 0.2
    # the peak efficiency sits before zero thrust and grows with pitch
    peaks = [c.peak_efficiency() for c in chart]
    assert all(0 < jp < jz for (_, jp), jz in zip(peaks, zero_thrust))
    assert [p[0] for p in peaks] == sorted(p[0] for p in peaks)
