"""Build the BLDC FMU, run its demo through fmpy, write the reference CSV and the README's plot.

Demo (voltage mode, default parameters): reference step 0 → 7 V at 10 ms, load torque step
0 → 2 N.m at 150 ms, 0.3 s; the switching mode, with the average-value and first-order modes' speed
beside it. Writes ``reference/CcppBldc_ref.csv`` (switching run, every second 0.1 ms sample) and
``bldc_step_response.png`` next to this script, and prints the README's tables comparing the
steady speed, the energy balance, the bus power and the efficiency of the modes.

    python fmus/bldc/make_reference.py
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from fmpy import simulate_fmu  # noqa: E402

from ccpp_cosim.bldc import BldcMotor  # noqa: E402
from ccpp_cosim.build import build_fmu, fmu_source  # noqa: E402

HERE = Path(__file__).resolve().parent
STEP = 1e-4
STOP = 0.3
COLUMNS = ("v_ref", "T_load", "omega_m", "speed_rpm", "hall_speed_rpm", "T_e", "i_a", "i_b",
           "i_c", "e_a", "v_a", "i_dc", "P_elec")


def demo_inputs() -> np.ndarray:
    rows = [(0.0, 0.0, 0.0), (0.01, 0.0, 0.0), (0.01, 7.0, 0.0), (0.15, 7.0, 0.0),
            (0.15, 7.0, 2.0), (STOP, 7.0, 2.0)]
    return np.array(rows, dtype=[("time", np.float64), ("v_ref", np.float64),
                                 ("T_load", np.float64)])


def run(fmu: Path, mode: int) -> np.ndarray:
    return simulate_fmu(str(fmu), stop_time=STOP, step_size=STEP, output_interval=STEP,
                        start_values={"mode": mode}, input=demo_inputs(), output=list(COLUMNS))


def write_csv(result: np.ndarray, path: Path) -> None:
    decimated = result[::2]
    header = ",".join(("time",) + COLUMNS)
    table = np.column_stack([decimated[name] for name in ("time",) + COLUMNS])
    path.parent.mkdir(exist_ok=True)
    np.savetxt(path, table, delimiter=",", header=header, comments="", fmt="%.6g")


def plot(switching: np.ndarray, average: np.ndarray, first_order: np.ndarray, path: Path) -> None:
    fig, axes = plt.subplots(4, 1, figsize=(9, 11), constrained_layout=True)
    t_ms = switching["time"] * 1e3
    ax = axes[0]
    ax.plot(t_ms, switching["speed_rpm"], label="switching")
    ax.plot(t_ms, switching["hall_speed_rpm"], lw=0.8, label="switching, Hall-edge speed")
    ax.plot(average["time"] * 1e3, average["speed_rpm"], "--", label="average-value")
    ax.plot(first_order["time"] * 1e3, first_order["speed_rpm"], ":",
            label="first-order (thesis eq. 4.1)")
    ax.set_ylabel("speed [rpm]")
    ax.set_title("BLDC step response: v_ref 0 → 7 V at 10 ms, T_load 0 → 2 N·m at 150 ms")
    ax.legend(loc="lower right", fontsize=8)
    ax = axes[1]
    ax.plot(t_ms, switching["T_e"], lw=0.8, label="T_e switching")
    ax.plot(average["time"] * 1e3, average["T_e"], "--", label="T_e average-value")
    ax.plot(t_ms, switching["T_load"], "k:", label="T_load")
    ax.set_ylabel("torque [N·m]")
    ax.legend(loc="upper right", fontsize=8)
    ax = axes[2]
    for phase in "abc":
        ax.plot(t_ms, switching[f"i_{phase}"], lw=0.8, label=f"i_{phase}")
    ax.set_ylabel("phase current [A]")
    ax.legend(loc="upper right", fontsize=8)
    ax = axes[3]
    window = (switching["time"] >= 0.25) & (switching["time"] <= 0.28)
    tw = t_ms[window]
    ax.plot(tw, switching["i_a"][window], label="i_a [A]")
    ax.plot(tw, switching["e_a"][window] / 10.0, label="e_a / 10 [V]")
    ax.plot(tw, switching["v_a"][window] / 10.0, lw=0.8, label="v_a / 10 [V]")
    ax.set_xlabel("time [ms]")
    ax.set_ylabel("phase a, zoom")
    ax.legend(loc="upper right", fontsize=8)
    for a in axes[:3]:
        a.grid(alpha=0.3)
    axes[3].grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)


#: steady operating points of the mode comparison table (README): parameters and inputs
OPERATING_POINTS = (
    {"v_ref": 5.0, "T_load": 0.5}, {"v_ref": 5.0, "T_load": 2.0}, {"v_ref": 7.0, "T_load": 1.0},
    {"v_ref": 9.0, "T_load": 4.0}, {"v_ref": 9.0, "T_load": 8.0},
    {"amp_mode": 1, "v_ref": 1.0, "B": 0.04}, {"amp_mode": 1, "v_ref": 2.0, "B": 0.08},
)


def steady_state(mode: int, values: dict) -> dict[str, float]:
    """Over 0.3–0.4 s, in process: mean ``speed`` [rad/s]; the energies [J] of
    :meth:`BldcMotor.energies` over the window (``electrical_in``, ``copper``, ``load``,
    ``friction``, ``stored_change``); ``bus_power`` [W] and ``efficiency`` (load + friction)
    / electrical input [1] from them."""
    motor = BldcMotor(mode=mode, **values)
    motor.initialize(0.0)
    speeds = []
    before = {}
    for k in range(400):
        if k == 300:
            before = motor.energies()
        motor.step(k * 1e-3, 1e-3)
        if k >= 300:
            speeds.append(motor.omega_m)
    after = motor.energies()
    window = {name: after[name] - before[name] for name in after}
    return {"speed": float(np.mean(speeds)), **window,
            "bus_power": window["electrical_in"] / 0.1,
            "efficiency": (window["load"] + window["friction"]) / window["electrical_in"]}


def _label(values: dict) -> str:
    return ", ".join(f"{k} = {v:g}" for k, v in values.items())


def mode_comparison() -> str:
    """Markdown table: steady mean speed of the switching and average-value modes."""
    lines = ["| operating point | switching [rpm] | average-value [rpm] | difference |",
             "| --- | --- | --- | --- |"]
    for values in OPERATING_POINTS:
        switching = steady_state(0, values)["speed"] * 60 / (2 * np.pi)
        average = steady_state(1, values)["speed"] * 60 / (2 * np.pi)
        lines.append(f"| {_label(values)} | {switching:.1f} | {average:.1f} | "
                     f"{100 * (average - switching) / switching:+.2f} % |")
    return "\n".join(lines)


def energy_comparison() -> str:
    """Markdown tables: the energy balance of each mode at the issue's point (7 V, 1.36 N.m,
    1.7 A), and the bus power and efficiency of the average-value mode against the switching
    model at the operating points of :func:`mode_comparison`."""
    lines = ["| mode (v_ref = 7, T_load = 1.36, 0.3–0.4 s) | electrical in [J] | copper [J] | "
             "load [J] | friction [J] | stored [J] | in − rest |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for mode, name in enumerate(("switching", "average-value", "first-order")):
        e = steady_state(mode, {"v_ref": 7.0, "T_load": 1.36})
        rest = e["copper"] + e["load"] + e["friction"] + e["stored_change"]
        lines.append(f"| {name} | {e['electrical_in']:.4f} | {e['copper']:.4f} | "
                     f"{e['load']:.4f} | {e['friction']:.4f} | {e['stored_change']:.4f} | "
                     f"{100 * (e['electrical_in'] - rest) / e['electrical_in']:+.3f} % |")
    lines += ["", "| operating point | bus power switching [W] | average-value [W] | difference | "
              "efficiency switching | average-value |", "| --- | --- | --- | --- | --- | --- |"]
    for values in OPERATING_POINTS:
        switching, average = steady_state(0, values), steady_state(1, values)
        lines.append(f"| {_label(values)} | {switching['bus_power']:.2f} | "
                     f"{average['bus_power']:.2f} | "
                     f"{100 * (average['bus_power'] / switching['bus_power'] - 1):+.2f} % | "
                     f"{100 * switching['efficiency']:.2f} % | "
                     f"{100 * average['efficiency']:.2f} % |")
    return "\n".join(lines)


def main(out: Path) -> None:
    with tempfile.TemporaryDirectory(prefix="ccpp_bldc_ref_") as tmp:
        fmu = build_fmu(fmu_source(HERE / "ccpp_bldc_fmu.py"), Path(tmp))
        switching = run(fmu, 0)
        average = run(fmu, 1)
        first_order = run(fmu, 2)
    write_csv(switching, out / "reference" / "CcppBldc_ref.csv")
    plot(switching, average, first_order, out / "bldc_step_response.png")
    steady = switching["time"] > 0.25
    print(f"mean speed 250-300 ms: switching {switching['speed_rpm'][steady].mean():.2f} rpm, "
          f"average-value {average['speed_rpm'][average['time'] > 0.25].mean():.2f} rpm")
    print(mode_comparison())
    print()
    print(energy_comparison())


if __name__ == "__main__":
    from ccpp_cosim.reference_script import run_script

    run_script(main, HERE, __doc__)
