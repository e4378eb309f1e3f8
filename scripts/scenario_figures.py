"""Run every built-in scenario and write the figures and numbers quoted in README.md.

For each scenario (ccpp_cosim/systems/*.toml except the lag-chain placeholder): the figures of
its [[plots]] (as ``ccpp-cosim run --scenario NAME`` draws them, polar plots and time windows
included) into docs/figures/, plus the thesis-thrust-table sweep against the thesis's measured
Table 3.5 (:func:`thrust_table_comparison`). The key numbers go to
docs/figures/scenario-numbers.md.

Usage: python scripts/scenario_figures.py [--mode fmu|in-process] [--only NAME ...]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ccpp_cosim import systems  # noqa: E402
from ccpp_cosim.master import Simulation, load_system, read_results  # noqa: E402
from ccpp_cosim.master.plot import plot_spec  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "docs" / "figures"
SCENARIOS = ("ccpp", "rpm-step", "pitch-fig13", "thrust-vector", "thesis-altitude",
             "thesis-thrust-table")

#: Thesis Table 3.5: measured lift [N] of the bench propeller, rows rpm, columns pitch [deg].
from ccpp_cosim.propeller.thesis_table import LIFT_N as TABLE_35  # noqa: E402
from ccpp_cosim.propeller.thesis_table import PITCH_DEG as TABLE_35_PITCH  # noqa: E402
from ccpp_cosim.propeller.thesis_table import RPM as TABLE_35_RPM  # noqa: E402


def hold_ends(columns: dict[str, np.ndarray], spec, signal: str) -> np.ndarray:
    """Value of ``signal`` just before each event time of a sweep (the end of each hold)."""
    times = sorted({e.time for e in spec.events if e.time > 0} | {spec.stop_time})
    t = columns["time"]
    return np.array([columns[signal][np.searchsorted(t, ti - 1e-9) - 1] for ti in times])


def thrust_table_comparison(csv: Path, spec, out_png: Path) -> tuple[Path, np.ndarray]:
    """The simulated sweep against Table 3.5: thrust against rpm, one line per pitch."""
    columns, _ = read_results(csv)
    simulated = hold_ends(columns, spec, "rotor.thrust_mean").reshape(len(TABLE_35_RPM),
                                                                      len(TABLE_35_PITCH))
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    for j, pitch in enumerate(TABLE_35_PITCH):
        line, = ax.plot(TABLE_35_RPM, simulated[:, j], "-", label=f"{pitch}° simulated")
        ax.plot(TABLE_35_RPM, TABLE_35[:, j], "o--", color=line.get_color(), markersize=4,
                label=f"{pitch}° measured (Table 3.5)")
    ax.set_xlabel("shaft speed [rpm]")
    ax.set_ylabel("thrust [N]")
    ax.set_title("Thesis bench rotor: blade-element model against the measured lift")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="x-small", ncol=2)
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)
    plt.close(fig)
    return out_png, simulated


def settle_time(t: np.ndarray, y: np.ndarray, target: float, tol: float, after: float,
                before: float) -> float:
    """First time after ``after`` from which |y − target| ≤ tol up to ``before`` [s]."""
    w = (t >= after) & (t <= before)
    outside = np.nonzero(np.abs(y[w] - target) > tol)[0]
    return float(t[w][outside[-1] + 1] - after) if len(outside) else 0.0


def numbers(name: str, columns: dict[str, np.ndarray], spec) -> list[str]:
    """The numbers README.md quotes, as Markdown bullets."""
    t = columns["time"]
    lines = []
    if name == "ccpp":
        s = columns["bldc.speed_rpm"]
        lines.append(f"- spin-up 0 → 450 rpm: within 1 % after "
                     f"{settle_time(t, s, 450.0, 4.5, 0.0, 1.0):.3f} s")
        moving = np.any([columns[f"controller.direction_{j}"] != 0 for j in (1, 2, 3)], axis=0)
        lines.append(f"- pitch 20° collective, 10° cyclic 1 at 1.0 s: actuators stopped "
                     f"{t[np.nonzero(moving)[0][-1] + 1] - 1.0:.3f} s later; settings reached "
                     f"{columns['linkage.collective'][-1]:.2f}°, "
                     f"{columns['linkage.cyclic1'][-1]:.2f}°, "
                     f"{columns['linkage.cyclic2'][-1]:.2f}°")
        w = t > 2.0
        lines.append(f"- steady (2–3 s): speed {s[w].mean():.1f} rpm ± {s[w].std():.1f} rms, "
                     f"thrust {columns['propeller.thrust_mean'][w].mean():.1f} N, side force "
                     f"({columns['propeller.force_y_mean'][w].mean():.2f}, "
                     f"{columns['propeller.force_z_mean'][w].mean():.2f}) N, torque "
                     f"{columns['propeller.torque'][w].mean():.3f} N·m, drive reference "
                     f"{columns['controller.v_ref'][w].mean():.3f} V")
    elif name == "rpm-step":
        s = columns["bldc.speed_rpm"]
        lines.append(f"- 400 → 600 rpm step at 1.0 s: within 1 % (6 rpm) after "
                     f"{settle_time(t, s, 600.0, 6.0, 1.0, 1.6):.3f} s")
        dip = 600.0 - s[(t > 1.6) & (t < 2.1)].min()
        lines.append(f"- +1 N·m load at 1.6 s: speed dips by {dip:.1f} rpm, back within 1 % after "
                     f"{settle_time(t, s, 600.0, 6.0, 1.6, 2.1):.3f} s")
        w = (t > 1.3) & (t < 1.6)
        torque = columns["propeller.torque"][w].mean()
        w = t > 2.3
        lines.append(f"- 600 → 450 rpm at 2.3 s with Kp doubled at 2.2 s: undershoot "
                     f"{450.0 - s[w].min():.1f} rpm, ripple after 2.5 s "
                     f"{s[t > 2.5].std():.2f} rpm rms, within 1 % after "
                     f"{settle_time(t, s, 450.0, 4.5, 2.3, spec.stop_time):.3f} s")
        w = (t > 1.3) & (t < 1.6)
        lines.append(f"- 600 rpm at 15°: propeller torque {torque:.3f}"
                     f" N·m, thrust {columns['propeller.thrust'][w].mean():.1f} N, speed ripple "
                     f"{s[w].std():.2f} rpm rms (switching motor)")
    elif name == "pitch-fig13":
        for k, (cmd, setting) in enumerate(((29.0, "collective"), (-20.0, "cyclic1"),
                                            (0.0, "cyclic2"))):
            lines.append(f"- {setting}: commanded {cmd:g}°, reached "
                         f"{columns['linkage.' + setting][-1]:.3f}°")
        moving = np.any([columns[f"controller.direction_{j}"] != 0 for j in (1, 2, 3)], axis=0)
        lines.append(f"- last actuator stopped {t[np.nonzero(moving)[0][-1] + 1] - 0.5:.3f} s "
                     "after the command")
    elif name == "thrust-vector":
        w = columns["controller.force_y_cmd"] ** 2 + columns["controller.force_z_cmd"] ** 2 > 1
        err = np.hypot(columns["propeller.force_y_mean"] - columns["controller.force_y_cmd"],
                       columns["propeller.force_z_mean"] - columns["controller.force_z_cmd"])
        ends = [ti - 1e-3 for ti in sorted({e.time for e in spec.events if e.time > 0})][1:]
        at_ends = [err[np.searchsorted(t, ti)] for ti in ends]
        lines.append(f"- side-force error at the end of each 0.4 s hold: median "
                     f"{np.median(at_ends):.2f} N, max {np.max(at_ends):.2f} N (demand 5 N)")
        lines.append(f"- thrust during the sweep: {columns['propeller.thrust_mean'][w].min():.1f}–"
                     f"{columns['propeller.thrust_mean'][w].max():.1f} N (demand 30 N)")
    elif name == "thesis-altitude":
        for tag in ("fixed", "variable"):
            lines.append(f"- {tag} pitch: IAE {columns[f'vehicle_{tag}.iae'][-1]:.2f} m·s over "
                         f"{spec.stop_time:g} s, max |error| "
                         f"{np.abs(columns[f'vehicle_{tag}.altitude_error']).max():.2f} m")
    elif name == "thesis-thrust-table":
        pass  # written by thrust_table_comparison's caller
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--mode", choices=("fmu", "in-process"), default="fmu")
    parser.add_argument("--only", nargs="*", default=None, help="scenario names")
    args = parser.parse_args()
    FIGURES.mkdir(parents=True, exist_ok=True)
    report = ["# Scenario numbers", "",
              f"Written by `scripts/scenario_figures.py` (mode {args.mode}).", ""]
    with tempfile.TemporaryDirectory(prefix="ccpp_scenarios_") as tmp:
        for name in args.only or SCENARIOS:
            spec = load_system(systems.available()[name])
            result = Simulation(spec, mode=args.mode).run(Path(tmp) / name, progress=False)
            print(f"{name}: {result.end_time:g} s in {result.wall_time:.1f} s wall")
            for k, plot in enumerate(spec.plots, start=1):
                png = plot_spec(result.csv, plot, FIGURES / f"{name}-{k}.png", spec.events)
                print(f"  {png.relative_to(ROOT)}")
            columns, _ = read_results(result.csv)
            report += [f"## {name}", ""] + numbers(name, columns, spec)
            if name == "thesis-thrust-table":
                png, simulated = thrust_table_comparison(result.csv, spec,
                                                         FIGURES / f"{name}-table35.png")
                print(f"  {png.relative_to(ROOT)}")
                ratio = simulated / TABLE_35
                report.append("| rpm | " + " | ".join(f"{p}° sim / meas [N]"
                                                      for p in TABLE_35_PITCH) + " |")
                report.append("|---|" + "---|" * len(TABLE_35_PITCH))
                for i, rpm in enumerate(TABLE_35_RPM):
                    report.append(f"| {rpm} | " + " | ".join(
                        f"{simulated[i, j]:.3f} / {TABLE_35[i, j]:.3f}"
                        for j in range(len(TABLE_35_PITCH))) + " |")
                report.append("")
                report.append("- simulated/measured at 5000 rpm: " + ", ".join(
                    f"{p}° {ratio[4, j]:.2f}" for j, p in enumerate(TABLE_35_PITCH) if p))
            report.append("")
    out = FIGURES / "scenario-numbers.md"
    if args.only:
        print("\n".join(report))
    else:
        out.write_text("\n".join(report) + "\n", encoding="utf-8")
        print(f"numbers: {out.relative_to(ROOT)}")


if __name__ == "__main__":
    from ccpp_cosim.master.components import exit_process

    exit_process(main(), force=True)   # past pythonfmu's exit-time finaliser (see there)
