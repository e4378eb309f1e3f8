"""Build the propeller FMU, run its demo with fmpy.simulate_fmu, write the reference CSV and plot.

Demo (underwater CCPP preset, dynamic Pitt–Peters inflow, 2 ms steps, 2 s): the shaft spins up
from rest to 45 rad/s (430 rpm) in 0.3 s at zero pitch, the collective steps to 20° at 0.4 s,
cyclic 1 of 5° is added at 1.0 s and turned into cyclic 2 of 5° at 1.5 s (the cyclic phase
rotated by 90°: the side force and hub moment turn by 90°).

    python fmus/propeller/make_reference.py

writes reference/CcppPropeller_ref.csv and propeller_demo.png next to this script.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from fmpy import simulate_fmu
from fmpy.util import write_csv

from ccpp_cosim.build import build_fmu, fmu_source

HERE = Path(__file__).resolve().parent
STOP, STEP, OUTPUT_INTERVAL = 2.0, 2e-3, 4e-3
OMEGA, SPIN_UP = 45.0, 0.3
OUTPUTS = ["omega", "shaft_angle", "collective", "cyclic1", "cyclic2",
           "thrust", "force_y", "force_z", "torque", "moment_y", "moment_z", "power",
           "thrust_mean", "force_y_mean", "force_z_mean", "torque_mean", "moment_y_mean",
           "moment_z_mean", "power_mean", "v_induced_mean", "v_induced_cos", "v_induced_sin"]


def demo_inputs() -> np.ndarray:
    """Input table sampled every 1 ms (fmpy interpolates linearly between samples)."""
    t = np.arange(0.0, STOP + 1e-9, 1e-3)
    omega = OMEGA * np.clip(t / SPIN_UP, 0.0, 1.0)
    shaft_angle = np.where(t < SPIN_UP, 0.5 * OMEGA * t ** 2 / SPIN_UP,
                           0.5 * OMEGA * SPIN_UP + OMEGA * (t - SPIN_UP))

    def steps(changes: list[tuple[float, float]]) -> np.ndarray:
        value = np.zeros_like(t)
        for time, level in changes:
            value[t >= time] = level
        return value

    collective = steps([(0.4, 20.0)])
    cyclic1 = steps([(1.0, 5.0), (1.5, 0.0)])
    cyclic2 = steps([(1.5, 5.0)])
    columns = {"time": t, "omega": omega, "shaft_angle": shaft_angle, "v_axial": 0.0 * t,
               "collective": collective, "cyclic1": cyclic1, "cyclic2": cyclic2,
               **{f"blade_pitch_{i}": 0.0 * t for i in range(1, 5)}}
    table = np.zeros(t.size, dtype=[(n, float) for n in columns])
    for name, column in columns.items():
        table[name] = column
    return table


def plot(result: np.ndarray, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = result["time"]
    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    axes[0].plot(t, result["collective"], label="collective [deg]")
    axes[0].plot(t, result["cyclic1"], label="cyclic 1 [deg]")
    axes[0].plot(t, result["cyclic2"], label="cyclic 2 [deg]")
    axes[0].plot(t, result["omega"] / 5, label="omega/5 [rad/s]")
    axes[0].set_title("CCPP propeller FMU demo: underwater preset, dynamic Pitt-Peters inflow")
    axes[1].plot(t, result["thrust"], lw=0.8, label="thrust (instantaneous)")
    axes[1].plot(t, result["thrust_mean"], label="thrust_mean [N]")
    axes[1].plot(t, 20 * result["torque_mean"], label="20 x torque_mean [N.m]")
    axes[2].plot(t, result["force_y"], lw=0.6, alpha=0.6, label="force_y")
    axes[2].plot(t, result["force_z"], lw=0.6, alpha=0.6, label="force_z")
    axes[2].plot(t, result["force_y_mean"], label="force_y_mean [N]")
    axes[2].plot(t, result["force_z_mean"], label="force_z_mean [N]")
    axes[3].plot(t, result["moment_y_mean"], label="moment_y_mean [N.m]")
    axes[3].plot(t, result["moment_z_mean"], label="moment_z_mean [N.m]")
    axes[3].plot(t, 10 * result["v_induced_mean"], label="10 x v_induced_mean [m/s]")
    axes[3].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(out: Path) -> None:
    with tempfile.TemporaryDirectory(prefix="ccpp_propeller_ref_") as tmp:
        fmu = build_fmu(fmu_source(HERE / "ccpp_propeller_fmu.py"), Path(tmp))
        result = simulate_fmu(str(fmu), stop_time=STOP, step_size=STEP,
                              output_interval=OUTPUT_INTERVAL, input=demo_inputs(),
                              start_values={"inflow_model": 1}, output=OUTPUTS)
    csv = out / "reference" / "CcppPropeller_ref.csv"
    csv.parent.mkdir(exist_ok=True)
    write_csv(str(csv), result)
    plot(result, out / "propeller_demo.png")
    print(f"wrote {csv} ({csv.stat().st_size / 1e3:.0f} kB) and {out / 'propeller_demo.png'}")


if __name__ == "__main__":
    from ccpp_cosim.reference_script import run_script

    run_script(main, HERE, __doc__)
