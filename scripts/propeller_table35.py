"""Thesis Table 3.5 (measured bench lift) against the blade-element model's thesis preset.

Prints measured and computed thrust side by side, the ratios T20/T15 and T15/T10 and the fitted
rpm exponent per pitch, and plots both. Nothing is fitted: the preset is the thesis' geometry
(7 in, 2 blades, 20 mm chord, Table 3.3 section, air) with steady inflow, as documented in
``ccpp_cosim.propeller.geometry.thesis_bench``; it is computed with each section polar: the
preset's (thesis Table 3.3 in QPROP's model) and the Reynolds-dependent NACA 0009 table from
NeuralFoil (``ccpp_cosim.propeller.airfoil.neuralfoil_naca0009``, scripts/naca0009_polar.py).

    python scripts/propeller_table35.py [out_dir] [--readme-figure]

writes ``out_dir/propeller_table35.png`` (default ./out); ``--readme-figure`` also writes the
figure the propeller README shows, ``fmus/propeller/propeller_table35.png``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from ccpp_cosim.propeller import geometry, loads
from ccpp_cosim.propeller.airfoil import neuralfoil_naca0009
from ccpp_cosim.propeller.thesis_table import LIFT_N as MEASURED
from ccpp_cosim.propeller.thesis_table import PITCH_DEG, RPM

README_FIGURE = Path(__file__).resolve().parents[1] / "fmus" / "propeller" / "propeller_table35.png"


def polars() -> dict[str, geometry.Rotor]:
    """The thesis bench with each section polar, by label."""
    bench = geometry.thesis_bench()
    return {"Table 3.3 (QPROP)": bench,
            "NeuralFoil NACA 0009": bench.with_changes(airfoil=neuralfoil_naca0009())}


def computed_table(rotor: geometry.Rotor) -> np.ndarray:
    """Revolution-averaged thrust [N] of ``rotor`` in hover at RPM × PITCH_DEG."""
    return np.array([[loads.revolution_averaged(rotor, n * math.pi / 30, 0.0, p, 0.0, 0.0).thrust
                      for p in PITCH_DEG] for n in RPM])


def rpm_exponent(thrust: np.ndarray) -> np.ndarray:
    """Least-squares exponent n of T ∝ rpm^n for each pitch column (NaN where the thrust is not
    positive: the computed 0° column is zero)."""
    exponents = []
    for column in thrust.T:
        ok = column > 0
        exponents.append(np.polyfit(np.log(RPM[ok]), np.log(column[ok]), 1)[0]
                         if ok.sum() >= 2 else math.nan)
    return np.array(exponents)


def report(measured: np.ndarray, computed: np.ndarray, label: str = "thesis_bench preset") -> str:
    lines = [f"Thrust [N]: measured (thesis Table 3.5) | computed ({label}) | ratio",
             "rpm    " + "".join(f"{f'{p:.0f} deg':>27}" for p in PITCH_DEG)]
    for i, n in enumerate(RPM):
        cells = []
        for m, c in zip(measured[i], computed[i]):
            ratio = c / m if m else math.nan
            cells.append(f"{m:8.4f} |{c:8.4f} |{ratio:6.2f}")
        lines.append(f"{n:5.0f}  " + "  ".join(cells))
    lines.append("")
    lines.append("rpm     T20/T15 meas  T20/T15 comp  T15/T10 meas  T15/T10 comp")
    for i, n in enumerate(RPM):
        lines.append(f"{n:5.0f}  {measured[i, 4] / measured[i, 3]:12.3f}  "
                     f"{computed[i, 4] / computed[i, 3]:12.3f}  "
                     f"{measured[i, 3] / measured[i, 2]:12.3f}  "
                     f"{computed[i, 3] / computed[i, 2]:12.3f}")
    lines.append("")
    lines.append("rpm exponent (T ∝ rpm^n)  " + "  ".join(f"{p:.0f} deg" for p in PITCH_DEG))
    for label, table in (("measured", measured), ("computed", computed)):
        cells = ("  n/a" if math.isnan(x) else f"{x:5.2f}" for x in rpm_exponent(table))
        lines.append(f"  {label:<24}" + "  ".join(cells))
    return "\n".join(lines)


def plot(measured: np.ndarray, computed: dict[str, np.ndarray], paths: list[Path]) -> None:
    """Thrust against rpm per pitch and against pitch at three speeds: the measurements as
    points, each polar's computation as lines (solid, dashed, …)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.8))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    styles = ("-", "--", ":")
    for j, p in enumerate(PITCH_DEG):
        left.plot(RPM, measured[:, j], "o", color=colours[j], label=f"{p:.0f}° measured")
        for style, (label, table) in zip(styles, computed.items()):
            left.plot(RPM, table[:, j], style, color=colours[j],
                      label=f"{p:.0f}° {label}" if j == 0 or style == "-" else None)
    left.set_xlabel("shaft speed [rpm]")
    left.set_ylabel("thrust [N]")
    left.set_title("Thesis Table 3.5 vs blade-element model")
    left.legend(fontsize=6, ncol=2)
    left.grid(alpha=0.3)
    for i in (1, 4, 7):
        colour = colours[i % len(colours)]
        right.plot(PITCH_DEG, measured[i], "o", color=colour, label=f"{RPM[i]:.0f} rpm measured")
        for style, (label, table) in zip(styles, computed.items()):
            right.plot(PITCH_DEG, table[i], style, color=colour,
                       label=f"{RPM[i]:.0f} rpm {label}")
    right.set_xlabel("blade pitch [deg]")
    right.set_ylabel("thrust [N]")
    right.set_title("thrust against pitch (stall plateau measured at 15–20°)")
    right.legend(fontsize=6)
    right.grid(alpha=0.3)
    fig.tight_layout()
    for path in paths:
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=110)
    plt.close(fig)


def comparison() -> dict[str, np.ndarray]:
    """The computed table with each polar (:func:`polars`), by label."""
    return {label: computed_table(rotor) for label, rotor in polars().items()}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("out_dir", nargs="?", default="out", type=Path)
    parser.add_argument("--readme-figure", action="store_true",
                        help=f"also write {README_FIGURE}")
    args = parser.parse_args(argv)
    computed = comparison()
    for label, table in computed.items():
        print(report(MEASURED, table, label))
        print()
    paths = [args.out_dir / "propeller_table35.png"]
    if args.readme_figure:
        paths.append(README_FIGURE)
    plot(MEASURED, computed, paths)
    for path in paths:
        print(f"wrote {path}")


if __name__ == "__main__":
    from ccpp_cosim.master.components import exit_process

    exit_process(main(), force=True)   # past pythonfmu's exit-time finaliser (see there)
