"""Build the linkage FMU, run the paper's Fig. 13 demo under fmpy, write the reference CSV and plot.

Demo: from the neutral position, auto mode is commanded to 29° collective, −20° cyclic 1, 0° cyclic 2
(the paper's Fig. 13 setting) while the shaft turns at 60 rpm. Written: reference/CcppLinkage_ref.csv
and linkage_fig13.png (actuator displacements, settings reached and measured, and the four blade
angles over the last revolution). Run: python fmus/linkage/make_reference.py
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from fmpy import simulate_fmu  # noqa: E402
from fmpy.util import write_csv  # noqa: E402

from ccpp_cosim.build import build_fmu, fmu_source  # noqa: E402

HERE = Path(__file__).resolve().parent
STOP = 2.0                      # s
SHAFT_SPEED = 2 * math.pi       # rad/s (60 rpm): one revolution per second
SETTING = {"collective_cmd": 29.0, "cyclic1_cmd": -20.0, "cyclic2_cmd": 0.0}
COLUMNS = ["L_1", "L_2", "L_3", "pulses_1", "pulses_2", "pulses_3", "V_pot_1", "V_pot_2",
           "V_pot_3", "collective", "cyclic1", "cyclic2", "collective_meas", "cyclic1_meas",
           "cyclic2_meas", "blade_pitch_1", "blade_pitch_2", "blade_pitch_3", "blade_pitch_4",
           "in_position"]


def run() -> np.ndarray:
    with tempfile.TemporaryDirectory(prefix="ccpp_linkage_") as tmp:
        fmu = build_fmu(fmu_source(HERE / "ccpp_linkage_fmu.py"), Path(tmp))
        shaft = np.array([(0.0, 0.0), (STOP, SHAFT_SPEED * STOP)],
                         dtype=[("time", float), ("shaft_angle", float)])
        return simulate_fmu(str(fmu), stop_time=STOP, step_size=1e-3, output_interval=5e-3,
                            start_values=SETTING, input=shaft, output=COLUMNS)


def plot(result: np.ndarray, path: Path) -> None:
    t = result["time"]
    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(13, 4))
    for j in (1, 2, 3):
        ax1.plot(t, result[f"L_{j}"], label=f"actuator {j}")
    ax1.set(xlabel="time [s]", ylabel="displacement from neutral [in]",
            title="Actuators at 3200 pulse/s (auto mode)")
    ax1.legend()
    for name, style in (("collective", "C0"), ("cyclic1", "C1"), ("cyclic2", "C2")):
        ax2.plot(t, result[name], style, label=f"{name} reached")
        ax2.plot(t, result[f"{name}_meas"], style + ":", label=f"{name} from pots")
    ax2.set(xlabel="time [s]", ylabel="setting [deg]", title="Settings: 29°, −20°, 0° (Fig. 13)")
    ax2.legend(fontsize=7)
    last = t >= STOP - 1.0
    shaft_deg = np.degrees(SHAFT_SPEED * t[last]) % 360.0
    order = np.argsort(shaft_deg)
    for i in (1, 2, 3, 4):
        ax3.plot(shaft_deg[order], np.degrees(result[f"blade_pitch_{i}"][last][order]),
                 label=f"blade {i}")
    ax3.set(xlabel="shaft angle (azimuth of blade 1) [deg]", ylabel="blade pitch [deg]",
            title="Blade angles over one revolution (eq. 1)", xlim=(0, 360))
    ax3.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(out: Path) -> None:
    result = run()
    (out / "reference").mkdir(exist_ok=True)
    write_csv(str(out / "reference" / "CcppLinkage_ref.csv"), result)
    plot(result, out / "linkage_fig13.png")


if __name__ == "__main__":
    from ccpp_cosim.reference_script import run_script

    run_script(main, HERE, __doc__)
