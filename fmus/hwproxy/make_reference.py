"""Build the hardware-proxy FMU, run it under fmpy.simulate_fmu against the rig emulator on a pty,
write the reference CSV and the plot.

Demo (1 s, 10 ms steps): the emulator serves the project's plant (BLDC motor in average mode,
swash-plate linkage in manual mode; ccpp_cosim.hw.plant.project_plant) in lockstep on a pty; the
proxy FMU gets an amplifier reference of 4 V from t = 0.1 s with the drive enabled, and actuator 1
runs at 2000 pulse/s (extend) from 0.2 s to 0.6 s. The same plant stepped directly with the same
inputs (the all-simulated run) is plotted over it: the curves differ only by the wire's
quantisation (0.01 rpm, 1 mV).

    python fmus/hwproxy/make_reference.py
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from fmpy import simulate_fmu

from ccpp_cosim.build import build_fmu, fmu_source
from ccpp_cosim.hw.emulator import PtyChannel, RigEmulator
from ccpp_cosim.hw.plant import PlantCommand, project_plant

HERE = Path(__file__).resolve().parent
STEP, STOP = 0.01, 1.0
OUTPUTS = ["v_ref", "pulse_rate_1", "hall_speed_rpm", "V_pot_1", "V_pot_2", "V_pot_3",
           "rig_state", "rig_time", "link_ok", "link_timeouts", "link_crc_errors"]


def inputs() -> np.ndarray:
    rows = [(0.0, 0.0, 0.0), (0.1, 0.0, 0.0), (0.1, 4.0, 0.0), (0.2, 4.0, 0.0),
            (0.2, 4.0, 2000.0), (0.6, 4.0, 2000.0), (0.6, 4.0, 0.0), (STOP, 4.0, 0.0)]
    return np.array(rows, dtype=[("time", float), ("v_ref", float), ("pulse_rate_1", float)])


def input_at(signal: np.ndarray, name: str, t: float) -> float:
    """The value simulate_fmu applies over the step starting at t (last row at or before t)."""
    index = np.searchsorted(signal["time"], t + 1e-12, side="right") - 1
    return float(signal[name][index])


def direct_run(signal: np.ndarray, times: np.ndarray) -> np.ndarray:
    """The same plant stepped without the link: the all-simulated reference."""
    plant = project_plant(1)
    plant.reset()
    speeds, pots = [], []
    for t in times[:-1]:
        command = PlantCommand(input_at(signal, "v_ref", t), True, 1,
                               (input_at(signal, "pulse_rate_1", t), 0.0, 0.0), (1, 0, 0))
        reading = plant.advance(command, STEP)
        speeds.append(reading.hall_speed_rpm)
        pots.append(reading.v_pots[0])
    return np.array(speeds), np.array(pots)


def run(fmu: Path) -> np.ndarray:
    channel = PtyChannel()
    with RigEmulator(channel, project_plant(1)) as emulator:
        result = simulate_fmu(str(fmu), stop_time=STOP, step_size=STEP, output_interval=STEP,
                              input=inputs(), output=OUTPUTS,
                              start_values={"port": emulator.device, "enable": True,
                                            "direction_1": 1})
        state = emulator.snapshot()
    assert state.outputs_safe, "rig not safe after the run"
    return result


def write_csv(result: np.ndarray, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    names = result.dtype.names
    with path.open("w", encoding="utf-8") as out:
        out.write(",".join(names) + "\n")
        for row in result:
            out.write(",".join(f"{float(row[n]):.9g}" for n in names) + "\n")


def plot(result: np.ndarray, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    times = result["time"]
    speed_direct, pot_direct = direct_run(inputs(), times)
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    axes[0].plot(times, result["v_ref"], label="v_ref [V]")
    axes[0].plot(times, result["pulse_rate_1"] / 1000, label="pulse_rate_1 [kpulse/s]")
    axes[0].set_ylabel("inputs")
    axes[0].legend(loc="upper right")
    axes[1].plot(times, result["hall_speed_rpm"], label="proxy over the pty (emulator)")
    axes[1].plot(times[1:], speed_direct, "--", label="plant stepped directly")
    axes[1].set_ylabel("hall_speed_rpm [rpm]")
    axes[1].legend(loc="lower right")
    axes[2].plot(times, result["V_pot_1"], label="proxy over the pty (emulator)")
    axes[2].plot(times[1:], pot_direct, "--", label="plant stepped directly")
    axes[2].set_ylabel("V_pot_1 [V]")
    axes[2].set_xlabel("time [s]")
    axes[2].legend(loc="lower right")
    fig.suptitle("CcppHardwareProxy against the rig emulator (lockstep, 10 ms steps)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    worst_speed = np.max(np.abs(result["hall_speed_rpm"][1:] - speed_direct))
    worst_pot = np.max(np.abs(result["V_pot_1"][1:] - pot_direct))
    print(f"largest difference to the direct run: {worst_speed:.4f} rpm, {1e3 * worst_pot:.3f} mV")


def main(out: Path) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        fmu = build_fmu(fmu_source(HERE / "ccpp_hwproxy_fmu.py"), Path(tmp))
        result = run(fmu)
    csv = out / "reference" / "CcppHardwareProxy_ref.csv"
    write_csv(result, csv)
    plot(result, out / "hwproxy_demo.png")
    print(f"wrote {csv} and {out / 'hwproxy_demo.png'}")


if __name__ == "__main__":
    from ccpp_cosim.reference_script import run_script

    run_script(main, HERE, __doc__)
