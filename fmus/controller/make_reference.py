"""Build the controller FMU, run its demo under fmpy.simulate_fmu, write the reference CSV and plot.

Demo (2 s, 1 ms steps): the controller FMU in closed loop with the project's plant models run in
process — the BLDC motor (ccpp_cosim.bldc.BldcMotor, average-value mode, torque-mode amplifier)
under a propeller-like load k_q ω² (3 N·m at 600 rpm), and three stepper actuators with the 16-bit
potentiometer DAQ (ccpp_cosim.linkage.actuator, .feedback). The loop is closed in simulate_fmu's
step callback: after each step the plants advance on the FMU's outputs and feed back their
measurements, the same one-step exchange as a co-simulation master.

Scenario: speed setpoint 400 rpm from rest at t = 0, a step to 600 rpm at t = 1.0 s; the paper's
Fig. 13 pitch setting (29° collective, −20° cyclic 1, 0° cyclic 2) commanded at t = 0.2 s.

    python fmus/controller/make_reference.py
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from fmpy import simulate_fmu

from ccpp_cosim.build import build_fmu, fmu_source
from ccpp_cosim.bldc import AmplifierMode, BldcMotor, SimulationMode
from ccpp_cosim.linkage.actuator import PULSES_PER_INCH, StepperActuator
from ccpp_cosim.linkage.feedback import PotentiometerDaq

HERE = Path(__file__).resolve().parent
STEP = 1e-3
STOP = 2.0
DECIMATE = 4
K_Q = 7.6e-4  # N·m·s²/rad², load torque k_q ω²
OUTPUTS = ["speed_setpoint_rpm", "speed_reference_rpm", "hall_speed_rpm", "v_ref", "enable",
           "speed_error_rpm",
           "collective_cmd", "cyclic1_cmd", "cyclic2_cmd",
           "L_target_1", "L_target_2", "L_target_3", "L_measured_1", "L_measured_2",
           "L_measured_3", "pulse_rate_1", "pulse_rate_2", "pulse_rate_3",
           "direction_1", "direction_2", "direction_3", "pitch_in_position"]


def scenario() -> np.ndarray:
    rows = [(0.0, 400.0, 0.0, 0.0), (0.2, 400.0, 0.0, 0.0), (0.2, 400.0, 29.0, -20.0),
            (1.0, 400.0, 29.0, -20.0), (1.0, 600.0, 29.0, -20.0), (STOP, 600.0, 29.0, -20.0)]
    return np.array(rows, dtype=[("time", float), ("speed_setpoint_rpm", float),
                                 ("collective_cmd", float), ("cyclic1_cmd", float)])


class ClosedLoop:
    """simulate_fmu step callback: advance the plants on the outputs, feed back measurements."""

    def __init__(self, description) -> None:
        self.refs = {v.name: v.valueReference for v in description.modelVariables}
        self.motor = BldcMotor(mode=int(SimulationMode.AVERAGE),
                               amp_mode=int(AmplifierMode.CURRENT))
        self.motor.initialize(0.0)
        stroke = int(1.2 * PULSES_PER_INCH)
        self.actuators = [StepperActuator(0, -stroke, stroke, max_rate=1e5) for _ in range(3)]
        self.daq = PotentiometerDaq()

    def __call__(self, time: float, recorder) -> bool:
        fmu, r = recorder.fmu, self.refs
        v_ref, = fmu.getReal([r["v_ref"]])
        enable, = fmu.getBoolean([r["enable"]])
        direction, d1, d2, d3 = fmu.getInteger([r["direction"], r["direction_1"],
                                                r["direction_2"], r["direction_3"]])
        rates = fmu.getReal([r["pulse_rate_1"], r["pulse_rate_2"], r["pulse_rate_3"]])
        m = self.motor
        m.v_ref, m.enable, m.direction = v_ref, bool(enable), direction
        m.T_load = K_Q * m.omega_m * abs(m.omega_m)
        m.step(time - STEP, STEP)
        hall = m.hall_speed_rpm
        for actuator, rate, d in zip(self.actuators, rates, (d1, d2, d3)):
            actuator.drive(rate, d, STEP)
        pots = self.daq.read([a.displacement_in for a in self.actuators])
        fmu.setReal([r["hall_speed_rpm"], r["V_pot_1"], r["V_pot_2"], r["V_pot_3"]], [hall, *pots])
        return True


def run(fmu: Path) -> np.ndarray:
    from fmpy import read_model_description
    loop = ClosedLoop(read_model_description(str(fmu)))
    return simulate_fmu(str(fmu), stop_time=STOP, step_size=STEP, output_interval=STEP,
                        input=scenario(), output=OUTPUTS, step_finished=loop)


def plot(result: np.ndarray, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = result["time"]
    fig, axes = plt.subplots(2, 3, figsize=(14, 6.5), sharex="col")
    for col, (window, title) in enumerate((((0.0, 0.25), "speed loop: start 0 → 400 rpm"),
                                           ((0.95, 1.25), "speed loop: step 400 → 600 rpm"))):
        shown = (t >= window[0]) & (t <= window[1])
        ax = axes[0, col]
        ax.plot(t[shown], result["speed_setpoint_rpm"][shown], "k--", lw=1, label="setpoint")
        ax.plot(t[shown], result["speed_reference_rpm"][shown], "k:", lw=1,
                label="ramped reference")
        ax.plot(t[shown], result["hall_speed_rpm"][shown], label="Hall speed")
        ax.set_ylabel("speed [rpm]")
        ax.set_title(title)
        ax.legend(loc="lower right")
        ax = axes[1, col]
        ax.plot(t[shown], result["v_ref"][shown], color="C1")
        ax.set_ylabel("v_ref [V]")
        ax.set_xlabel("time [s]")
    ax = axes[0, 2]
    for j in (1, 2, 3):
        ax.plot(t, result[f"L_target_{j}"], "--", color=f"C{j - 1}", lw=1)
        ax.plot(t, result[f"L_measured_{j}"], color=f"C{j - 1}", label=f"actuator {j}")
    ax.set_ylabel("displacement [in] (dashed: target)")
    ax.set_title("pitch loop: 29° collective, −20° cyclic 1 at 0.2 s", fontsize=10)
    ax.legend(loc="lower left")
    ax = axes[1, 2]
    for j in (1, 2, 3):
        ax.plot(t, result[f"direction_{j}"] * result[f"pulse_rate_{j}"], color=f"C{j - 1}",
                label=f"actuator {j}")
    ax.set_ylabel("direction × pulse rate [pulse/s]")
    ax.set_xlabel("time [s]")
    for a in axes.flat:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(out: Path) -> None:
    with tempfile.TemporaryDirectory(prefix="ccpp_controller_") as tmp:
        source = fmu_source(HERE / "ccpp_controller_fmu.py")
        fmu = build_fmu(source, Path(tmp))
        result = run(fmu)
        reference = out / "reference"
        reference.mkdir(exist_ok=True)
        sampled = result[::DECIMATE]
        header = ",".join(sampled.dtype.names)
        columns = np.column_stack([sampled[name].astype(float) for name in sampled.dtype.names])
        np.savetxt(reference / f"{source.model_identifier}_ref.csv", columns, delimiter=",",
                   header=header, comments="", fmt="%.7g")
        plot(result, out / "controller_steps.png")


if __name__ == "__main__":
    from ccpp_cosim.reference_script import run_script

    run_script(main, HERE, __doc__)
