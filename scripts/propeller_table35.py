"""Thesis Table 3.5 (measured bench lift) against the blade-element model's thesis preset.

Prints measured and computed thrust side by side, the ratios T20/T15 and T15/T10 and the fitted
rpm exponent per pitch, and plots both. Nothing is fitted: the preset is the thesis' geometry
(7 in, 2 blades, 20 mm chord, Table 3.3 section, air) with steady inflow, as documented in
``ccpp_cosim.propeller.geometry.thesis_bench``.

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
from ccpp_cosim.propeller.thesis_table import LIFT_N as MEASURED
from ccpp_cosim.propeller.thesis_table import PITCH_DEG, RPM

README_FIGURE = Path(__file__).resolve().parents[1] / "fmus" / "propeller" / "propeller_table35.png"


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


def report(measured: np.ndarray, computed: np.ndarray) -> str:
    lines = ["Thrust [N]: measured (thesis Table 3.5) | computed (thesis_bench preset) | ratio",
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


def plot(measured: np.ndarray, computed: np.ndarray, paths: list[Path]) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, p in enumerate(PITCH_DEG):
        left.plot(RPM, measured[:, j], "o", color=colours[j], label=f"{p:.0f}° measured")
        left.plot(RPM, computed[:, j], "-", color=colours[j], label=f"{p:.0f}° computed")
    left.set_xlabel("shaft speed [rpm]")
    left.set_ylabel("thrust [N]")
    left.set_title("Thesis Table 3.5 vs blade-element model")
    left.legend(fontsize=7, ncol=2)
    left.grid(alpha=0.3)
    for i in (1, 4, 7):
        right.plot(PITCH_DEG, measured[i], "o--", color=colours[i % len(colours)],
                   label=f"{RPM[i]:.0f} rpm measured")
        right.plot(PITCH_DEG, computed[i], "-", color=colours[i % len(colours)],
                   label=f"{RPM[i]:.0f} rpm computed")
    right.set_xlabel("blade pitch [deg]")
    right.set_ylabel("thrust [N]")
    right.set_title("thrust against pitch (stall plateau measured at 15–20°)")
    right.legend(fontsize=7)
    right.grid(alpha=0.3)
    fig.tight_layout()
    for path in paths:
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("out_dir", nargs="?", default="out", type=Path)
    parser.add_argument("--readme-figure", action="store_true",
                        help=f"also write {README_FIGURE}")
    args = parser.parse_args(argv)
    computed = computed_table(geometry.thesis_bench())
    print(report(MEASURED, computed))
    paths = [args.out_dir / "propeller_table35.png"]
    if args.readme_figure:
        paths.append(README_FIGURE)
    plot(MEASURED, computed, paths)
    for path in paths:
        print(f"wrote {path}")


if __name__ == "__main__":
    from ccpp_cosim.master.components import exit_process

    exit_process(main(), force=True)   # past pythonfmu's exit-time finaliser (see there)
