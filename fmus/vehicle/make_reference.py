"""Build the vehicle FMU, run its demo under fmpy.simulate_fmu, write the reference CSV and plot.

Demo: the thesis's comparison in miniature, one FMU instance per actuation. The rotor is closed
in simulate_fmu's step callback: the thesis's first-order motor (eq. 4.1, k_g = 20 1/s) on the
FMU's speed command and the propeller model's thesis bench rotor (ccpp_cosim.vehicle's
RotorThrustMap) for the thrust. Both vehicles start on the ground; the altitude reference steps to
1 m at 0.5 s and passes the 0.5 m/s climb-rate limit. Same PID gains (Table 4.2) in both.

Usage: python fmus/vehicle/make_reference.py
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
from fmpy import read_model_description, simulate_fmu

from ccpp_cosim.build import build_fmu, fmu_source
from ccpp_cosim.vehicle import RotorThrustMap

HERE = Path(__file__).resolve().parent
STEP, STOP, DECIMATE = 1e-3, 6.0, 10
K_G = 20.0  # 1/s, thesis eq. 4.1
OUTPUTS = ["z_ref", "z_cmd", "z", "v_z", "thrust_total", "thrust_demand", "omega_cmd",
           "collective", "iae"]


class Rotor:
    """simulate_fmu step callback: first-order motor and blade-element thrust of one rotor."""

    def __init__(self, description, thrust_map: RotorThrustMap) -> None:
        self.refs = {v.name: v.valueReference for v in description.modelVariables}
        self.map = thrust_map
        self.omega = 0.0
        self.speeds: list[float] = []

    def __call__(self, time: float, recorder) -> bool:
        fmu, r = recorder.fmu, self.refs
        omega_cmd, collective = fmu.getReal([r["omega_cmd"], r["collective"]])
        self.omega = omega_cmd + (self.omega - omega_cmd) * math.exp(-K_G * STEP)
        fmu.setReal([r["thrust"]], [self.map.thrust_at(self.omega, collective)])
        self.speeds.append(self.omega)
        return True


def run(fmu: Path, actuation: int, thrust_map: RotorThrustMap) -> tuple[np.ndarray, np.ndarray]:
    rotor = Rotor(read_model_description(str(fmu)), thrust_map)
    reference = np.array([(0.0, 0.0), (0.5, 0.0), (0.5, 1.0), (STOP, 1.0)],
                         dtype=[("time", float), ("z_ref", float)])
    result = simulate_fmu(str(fmu), stop_time=STOP, step_size=STEP, output_interval=STEP,
                          start_values={"actuation": actuation}, input=reference,
                          output=OUTPUTS, step_finished=rotor)
    speeds = np.concatenate([[0.0], rotor.speeds])[:len(result)]
    return result, speeds


def plot(runs: dict[str, tuple[np.ndarray, np.ndarray]], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    fixed = runs["fixed"][0]
    axes[0].plot(fixed["time"], fixed["z_ref"], "k--", lw=1, label="reference")
    axes[0].plot(fixed["time"], fixed["z_cmd"], "k:", lw=1, label="trajectory (0.5 m/s)")
    for tag, (result, speeds) in runs.items():
        t = result["time"]
        axes[0].plot(t, result["z"], label=f"{tag} pitch")
        axes[1].plot(t, result["thrust_total"], label=f"{tag} pitch")
        axes[2].plot(t, speeds * 30 / math.pi, label=f"{tag} pitch")
        axes[3].plot(t, result["collective"], label=f"{tag} pitch")
    for ax, label in zip(axes, ("altitude [m]", "total thrust [N]", "rotor speed [rpm]",
                                "collective [deg]")):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    axes[0].set_title("205 g vehicle, Table 4.2 PID: fixed pitch (motor speed, k_g = 20 1/s) "
                      "vs variable pitch", fontsize=10)
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(out: Path) -> None:
    thrust_map = RotorThrustMap(rotor=1, airfoil=0, pitch_min=0.0, pitch_max=20.0,
                                omega_table=5000 * math.pi / 30)
    with tempfile.TemporaryDirectory(prefix="ccpp_vehicle_") as tmp:
        source = fmu_source(HERE / "ccpp_vehicle_fmu.py")
        fmu = build_fmu(source, Path(tmp))
        runs = {tag: run(fmu, actuation, thrust_map)
                for tag, actuation in (("fixed", 0), ("variable", 1))}
    columns = {"time": runs["fixed"][0]["time"], "z_ref": runs["fixed"][0]["z_ref"]}
    for tag, (result, speeds) in runs.items():
        for name in OUTPUTS[1:]:
            columns[f"{name}_{tag}"] = result[name]
        columns[f"omega_{tag}"] = speeds
    reference = out / "reference"
    reference.mkdir(exist_ok=True)
    table = np.column_stack([np.asarray(v, dtype=float) for v in columns.values()])[::DECIMATE]
    np.savetxt(reference / f"{source.model_identifier}_ref.csv", table, delimiter=",",
               header=",".join(columns), comments="", fmt="%.7g")
    plot(runs, out / "vehicle_altitude.png")
    for tag, (result, _) in runs.items():
        print(f"{tag} pitch: IAE {result['iae'][-1]:.3f} m.s, final z {result['z'][-1]:.3f} m")


if __name__ == "__main__":
    from ccpp_cosim.reference_script import run_script

    run_script(main, HERE, __doc__)
