"""The whole CCPP in closed loop: the default system and the scenarios against physics.

Each test runs a built-in scenario (ccpp_cosim/systems/*.toml) with the average-value motor and a
short stop time, and checks it against a law that does not come from the run: the torque-mode
amplifier's steady reference, energy conservation across the co-simulation coupling, the linkage's
quantisation, the linearised altitude loops' characteristic roots, and FMU = in-process.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from ccpp_cosim import systems
from ccpp_cosim.bldc import BldcMotor
from ccpp_cosim.cli import main as cli_main
from ccpp_cosim.linkage import kinematics
from ccpp_cosim.linkage.actuator import INCH_PER_PULSE
from ccpp_cosim.master import Simulation, load_system, read_results
from ccpp_cosim.master.spec import Event, SystemSpec
from ccpp_cosim.vehicle import AltitudeVehicle

#: Speed tolerance the docs state (README.md, "The default system"): within 1 % of the setpoint.
SPEED_TOLERANCE = 0.01


def scenario(name: str, stop_time: float, **component_parameters: dict) -> SystemSpec:
    """A built-in system with a shorter stop time, every output recorded at every step, and some
    component parameters changed (e.g. the average-value motor)."""
    spec = load_system(systems.available()[name])
    components = tuple(
        replace(c, parameters={**c.parameters, **component_parameters[c.name]})
        if c.name in component_parameters else c for c in spec.components)
    return spec.with_changes(stop_time=stop_time, components=components, decimation=1)


def run(spec: SystemSpec, out: Path, mode: str = "in-process") -> dict[str, np.ndarray]:
    result = Simulation(spec, mode=mode).run(out, progress=False)
    assert result.status == "ok"
    return read_results(result.csv)[0]


def window(columns: dict[str, np.ndarray], start: float, stop: float) -> np.ndarray:
    t = columns["time"]
    return (t >= start - 1e-9) & (t <= stop + 1e-9)


@pytest.fixture(scope="module")
def rpm_step(tmp_path_factory: pytest.TempPathFactory) -> dict[str, np.ndarray]:
    """The paper's Fig. 11 scenario with the average-value motor: 0 → 400 → 600 rpm (1.0 s), +1 N·m
    of load from 1.6 s to 2.1 s, at 15° collective."""
    spec = scenario("rpm-step", 2.1, bldc={"mode": 1})
    return run(spec, tmp_path_factory.mktemp("rpm_step"))


def test_speed_loop_settles_on_the_setpoint_under_propeller_load(rpm_step) -> None:
    c = rpm_step
    kt, k_ref = BldcMotor.variable("kt").start, BldcMotor.variable("k_ref").start
    for setpoint, (start, stop) in ((400.0, (0.7, 1.0)), (600.0, (1.3, 1.6)), (600.0, (1.9, 2.1))):
        w = window(c, start, stop)
        speed = c["bldc.speed_rpm"][w]
        assert np.max(np.abs(speed - setpoint)) < SPEED_TOLERANCE * setpoint, (setpoint, start)
        # The load is the propeller (15° collective in water), not a token torque ...
        torque = c["bldc.T_load"][w]
        assert np.mean(c["propeller.torque"][w]) > 0.3
        # ... and in steady state the torque-mode amplifier's reference is T_load / (kt k_ref).
        assert np.mean(c["controller.v_ref"][w]) == pytest.approx(
            np.mean(torque) / (kt * k_ref), rel=0.03)
    # The propeller's torque grows with the square of the speed at fixed pitch (same inflow
    # angles): 600 rpm against 400 rpm is (3/2)² within a few per cent (Reynolds effects).
    q400 = np.mean(c["propeller.torque"][window(c, 0.7, 1.0)])
    q600 = np.mean(c["propeller.torque"][window(c, 1.3, 1.6)])
    assert q600 / q400 == pytest.approx(2.25, rel=0.05)
    # The 1 N·m disturbance is rejected: 0.3 s after it the speed is back within the tolerance
    # and the reference carries the extra 1 N·m / (kt k_ref).
    w = window(c, 1.9, 2.1)
    extra = np.mean(c["controller.v_ref"][w]) - np.mean(c["controller.v_ref"][window(c, 1.3, 1.6)])
    assert extra == pytest.approx(1.0 / (kt * k_ref), rel=0.05)


def test_shaft_power_into_the_propeller_equals_its_power_output(rpm_step) -> None:
    """Energy across the coupling: the motor's shaft work on the propeller (T_load ω on the motor's
    side, less the disturbance) equals the propeller's absorbed work (its power output), and the
    electromagnetic work equals the load work plus the change of kinetic energy (eq. 23, no
    friction by default)."""
    c = rpm_step
    w = window(c, 0.3, 2.1)
    t = c["time"][w]
    omega = c["bldc.omega_m"][w]
    shaft_to_propeller = np.trapezoid((c["bldc.T_load"][w] - c["load.T_2"][w]) * omega, t)
    absorbed = np.trapezoid(c["propeller.power"][w], t)
    assert absorbed > 20.0  # J: a real load over the window
    assert shaft_to_propeller == pytest.approx(absorbed, rel=5e-3)
    J = BldcMotor.variable("J").start
    kinetic = 0.5 * J * (omega[-1] ** 2 - omega[0] ** 2)
    electromagnetic = np.trapezoid(c["bldc.T_e"][w] * omega, t)
    load = np.trapezoid(c["bldc.T_load"][w] * omega, t)
    assert electromagnetic == pytest.approx(load + kinetic, rel=1e-2)


def test_pitch_scenario_reaches_the_fig13_setting_within_the_linkage_quantisation(
        tmp_path: Path) -> None:
    spec = scenario("pitch-fig13", 1.9, bldc={"mode": 1})
    c = run(spec, tmp_path)
    command = (29.0, -20.0, 0.0)
    target = kinematics.inverse(*command)
    reached = np.array([c[f"linkage.L_{j}"][-1] for j in (1, 2, 3)])
    # The on-off loop stops an actuator inside its deadband; the stepper sits on whole pulses.
    band = spec.component("controller").parameters.get("pitch_deadband", 0.001) + INCH_PER_PULSE
    assert np.all(np.abs(reached - target) <= band), reached - target
    end = window(c, 1.6, 1.9)
    for j in (1, 2, 3):
        assert np.all(c[f"controller.direction_{j}"][end] == 0)
        assert np.ptp(c[f"linkage.L_{j}"][end]) == 0.0
    # The settings reached are those of the reached displacements, and every setting the band
    # admits (its corners through the forward kinematics) brackets them.
    settings = np.array([c["linkage.collective"][-1], c["linkage.cyclic1"][-1],
                         c["linkage.cyclic2"][-1]])
    corners = np.array([kinematics.forward(target + band * np.array(signs), tolerance_deg=5.0)
                        for signs in np.ndindex(2, 2, 2) for signs in [np.array(signs) * 2 - 1]])
    low, high = corners.min(axis=0), corners.max(axis=0)
    margin = 0.01  # deg: forward() clamps the corners onto the ranges, the reached setting is not
    assert np.all(settings >= low - margin) and np.all(settings <= high + margin)
    # Collective and cyclic 1 are well conditioned here: a band's worth of actuator error moves
    # them by about a tenth of a degree.
    assert abs(settings[0] - 29.0) < 0.15 and abs(settings[1] + 20.0) < 0.15


def altitude_roots(k_g_or_servo: float) -> np.ndarray:
    """Roots of the linearised altitude loop: mass m under the Table 4.2 PID (thrust output,
    derivative on the altitude through the filter Tf) and a first-order thrust lag of time
    constant ``k_g_or_servo`` [s] (the motor's 1/k_g for fixed pitch, the servo's for variable)."""
    d = {v.name: v.start for v in AltitudeVehicle.variables}
    m, kp, ki, kd, tf = d["mass"], d["kp"], d["ki"], d["kd"], d["t_filter"]
    P = np.poly1d
    # characteristic: m s² (τ s + 1) s (Tf s + 1) + (kp s + ki)(Tf s + 1) + kd s²
    char = (P([m, 0, 0]) * P([k_g_or_servo, 1]) * P([1, 0]) * P([tf, 1])
            + P([kp, ki]) * P([tf, 1]) + P([kd, 0, 0]))
    return char.r


def test_variable_pitch_tracks_altitude_better_than_fixed_pitch_with_the_same_gains(
        tmp_path: Path) -> None:
    spec = scenario("thesis-altitude", 5.0)
    fixed, variable = spec.component("vehicle_fixed"), spec.component("vehicle_variable")
    for gain in ("kp", "ki", "kd", "t_filter", "mass"):
        assert fixed.parameters.get(gain) == variable.parameters.get(gain)
    k_g = spec.component("motor_fixed").parameters.get("k_g", BldcMotor.variable("k_g").start)
    assert k_g == 20.0 and spec.component("motor_fixed").parameters["mode"] == 2
    c = run(spec, tmp_path)
    iae_fixed, iae_variable = c["vehicle_fixed.iae"][-1], c["vehicle_variable.iae"][-1]
    assert iae_variable < iae_fixed
    # Why, from the linearised loops: with the motor's lag 1/k_g = 50 ms the Table 4.2 gains
    # leave a pair of roots in the right half-plane (Routh: needs kd > kp/k_g); with the 5 ms
    # servo every root is in the left half-plane. The runs agree: the fixed-pitch error grows,
    # the variable-pitch vehicle holds the 1 m it reached.
    servo = AltitudeVehicle.variable("servo_time_constant").start
    assert np.max(altitude_roots(1.0 / k_g).real) > 0.5
    assert np.max(altitude_roots(servo).real) < 0.0
    early, late = window(c, 2.0, 3.0), window(c, 4.0, 5.0)
    err_fixed = np.abs(c["vehicle_fixed.altitude_error"])
    assert np.max(err_fixed[late]) > 2.0 * np.max(err_fixed[early])
    assert np.max(np.abs(c["vehicle_variable.z"][late] - 1.0)) < 0.05


@pytest.mark.parametrize("events", [
    {},                                                           # the default: 450 rpm, 20 deg
    {"controller.speed_setpoint_rpm@0": 900.0, "controller.collective_cmd@1": 29.0,
     "controller.cyclic1_cmd@1": -20.0},                          # the edge of the envelope
], ids=["default", "900rpm-29deg"])
def test_default_step_is_converged_against_half_of_it(events, tmp_path: Path) -> None:
    """The default system's communication step: steady means of speed, torque, thrust and side
    force within 0.5 % of the same run at half the step."""
    from ccpp_cosim.master.spec import apply_values

    base = scenario("ccpp", 3.0)
    means = []
    for k, step in enumerate((base.step, base.step / 2)):
        spec = apply_values(base, {"system.step": step, **events})
        c = run(spec, tmp_path / str(k))
        steady = window(c, 2.0, 3.0)
        means.append(np.array([c[name][steady].mean() for name in (
            "bldc.speed_rpm", "propeller.torque", "propeller.thrust_mean",
            "propeller.force_z_mean")]))
    np.testing.assert_allclose(means[0], means[1], rtol=5e-3)


def test_fmu_mode_equals_in_process_mode(tmp_path: Path) -> None:
    spec = scenario("ccpp", 0.25).with_changes(events=(
        Event(0.0, ("controller", "speed_setpoint_rpm"), 450.0),
        Event(0.05, ("controller", "collective_cmd"), 20.0),
        Event(0.05, ("controller", "cyclic1_cmd"), 10.0)))
    in_process = run(spec, tmp_path / "in-process")
    fmu = run(spec, tmp_path / "fmu", mode="fmu")
    assert in_process.keys() == fmu.keys()
    assert np.max(np.abs(in_process["linkage.collective"])) > 1.0  # the pitch moved
    for name in in_process:
        np.testing.assert_allclose(fmu[name], in_process[name], rtol=1e-9, atol=1e-12,
                                   err_msg=name)


def test_default_system_is_the_ccpp_and_runs_through_the_fmus_from_the_cli(
        tmp_path: Path) -> None:
    assert systems.DEFAULT_SYSTEM == "ccpp"
    code = cli_main(["run", "--stop-time", "0.02", "--out", str(tmp_path), "--no-progress"])
    assert code == 0
    columns, units = read_results(tmp_path / "ccpp.csv")
    assert units["bldc.speed_rpm"] == "rpm" and units["linkage.V_pot_1"] == "V"
    assert len(columns["time"]) >= 3
    assert sorted(p.name for p in tmp_path.glob("ccpp-*.png")) == ["ccpp-1.png", "ccpp-2.png"]
    summary = (tmp_path / "run.json").read_text()
    assert summary.count('"fmu"') >= 5  # mode and the four components


@pytest.mark.parametrize("name", ["ccpp", "rpm-step", "pitch-fig13", "thrust-vector",
                                  "thesis-altitude", "thesis-thrust-table"])
def test_every_scenario_loads_connects_and_plots_recorded_signals(name: str) -> None:
    spec = load_system(systems.available()[name])
    simulation = Simulation(spec, mode="in-process")  # checks every connection, unit, event
    simulation.close()
    recorded = set(spec.outputs)
    for plot in spec.plots:
        for panel in plot.panels:
            assert set(panel) <= recorded, (plot.title, set(panel) - recorded)


def test_set_on_the_command_line_changes_an_event_value_and_a_parameter(tmp_path: Path) -> None:
    """``run --set``: the speed setpoint event to 600 rpm and the in-process average motor; the
    speed loop then holds 600 rpm (its stated tolerance), not the file's 450."""
    code = cli_main(["run", "--mode", "in-process", "--stop-time", "1.0", "--no-plots",
                     "--no-progress", "--out", str(tmp_path),
                     "--set", "controller.speed_setpoint_rpm@0=600", "--set", "bldc.mode=1"])
    assert code == 0
    columns, _ = read_results(tmp_path / "ccpp.csv")
    late = window(columns, 0.7, 1.0)
    assert abs(columns["bldc.speed_rpm"][late].mean() - 600.0) <= SPEED_TOLERANCE * 600.0


@pytest.mark.parametrize("setting, message", [
    ("controller.speed_setpoint_rpm@5=600", "no such event"),
    ("nosuch.x=1", "no component 'nosuch'"),
    ("system.step=-1", "must be a positive number"),
    ("bldc", "is not component.variable=value"),
])
def test_set_refuses_what_the_system_does_not_have_in_one_line(setting, message, tmp_path: Path,
                                                               capsys) -> None:
    code = cli_main(["run", "--set", setting, "--out", str(tmp_path), "--no-progress"])
    error = capsys.readouterr().err.strip()
    assert code != 0 and message in error and "\n" not in error
    assert not (tmp_path / "ccpp.csv").exists()
