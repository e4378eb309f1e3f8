"""The open-water chart of a sweep over advance ratio × pitch setting (ITTC conventions).

A sweep whose figures read an :class:`ccpp_cosim.propeller.open_water.OpenWaterRig`'s ``KT``,
``KQ`` and ``eta0`` and that has an ``….advance_ratio`` axis is an open-water test: its plot is
the chart of a controllable-pitch propeller (K_T, 10 K_Q and η₀ against J, one curve per value of
the other axis) and its table the figures a designer reads off it: at J = 0 K_T, 10 K_Q, the
figure of merit and thrust per shaft power; the J of zero thrust; the peak η₀ and its J.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ccpp_cosim.sweep.spec import SweepSpec

COEFFICIENTS = ("KT", "KQ", "eta0")
ADVANCE_RATIO = "advance_ratio"


@dataclass(frozen=True)
class Curve:
    """One pitch setting's points, by increasing J [1]: K_T, K_Q, η₀ [1]; FM [1], thrust [N] and
    shaft power [W] where the sweep records them (else NaN)."""

    setting: float
    J: np.ndarray
    KT: np.ndarray
    KQ: np.ndarray
    eta0: np.ndarray
    FM: np.ndarray
    thrust: np.ndarray
    power: np.ndarray

    def zero_thrust_J(self) -> float:
        """J where K_T first falls through 0 (linear between points); NaN if it does not."""
        below = np.flatnonzero(self.KT <= 0.0)
        if below.size == 0 or below[0] == 0:
            return math.nan
        k = int(below[0])
        j0, j1, k0, k1 = self.J[k - 1], self.J[k], self.KT[k - 1], self.KT[k]
        return float(j0 + (j1 - j0) * k0 / (k0 - k1))

    def peak_efficiency(self) -> tuple[float, float]:
        """(η₀ max [1], its J [1]) among the points with thrust, refined by the parabola through
        the best point and its neighbours (the grid's own point at an end of the range)."""
        eta = np.where(self.KT > 0.0, self.eta0, -np.inf)
        k = int(np.argmax(eta))
        if not np.isfinite(eta[k]):
            return math.nan, math.nan
        if 0 < k < len(eta) - 1 and np.all(np.isfinite(eta[k - 1:k + 2])):
            a, b, c = np.polyfit(self.J[k - 1:k + 2], eta[k - 1:k + 2], 2)
            if a < 0:
                j = -b / (2 * a)
                return float(np.polyval((a, b, c), j)), float(j)
        return float(eta[k]), float(self.J[k])


def chart_axes(spec: SweepSpec) -> tuple[str, str, dict[str, str]] | None:
    """(advance-ratio axis, setting axis, coefficient → figure name) when the sweep is an
    open-water test (see the module docstring), else None."""
    by_variable = {f.signal.split(".", 1)[1]: f.name for f in spec.figures}
    if not all(name in by_variable for name in COEFFICIENTS):
        return None
    axes = [a.name for a in spec.axes if len(a.values) > 1]
    advance = [a for a in axes if a.split(".", 1)[-1] == ADVANCE_RATIO]
    others = [a for a in axes if a not in advance]
    if len(advance) != 1 or len(others) != 1:
        return None
    extra = {"FM": "FM", "thrust": "thrust_mean", "power": "power_mean"}
    names = {key: by_variable[key] for key in COEFFICIENTS}
    names.update({key: by_variable[var] for key, var in extra.items() if var in by_variable})
    return advance[0], others[0], names


def curves(columns: dict[str, np.ndarray], advance: str, setting: str,
           names: dict[str, str]) -> list[Curve]:
    """The chart's curves from a sweep table's columns (successful runs only)."""
    ok = columns["status"] == "ok"
    result = []
    for value in np.unique(columns[setting][ok]):
        rows = ok & (columns[setting] == value)
        order = np.argsort(columns[advance][rows], kind="stable")

        def column(key: str) -> np.ndarray:
            if key not in names:
                return np.full(order.size, np.nan)
            return np.asarray(columns[names[key]][rows], dtype=float)[order]

        result.append(Curve(float(value), np.asarray(columns[advance][rows], float)[order],
                            column("KT"), column("KQ"), column("eta0"), column("FM"),
                            column("thrust"), column("power")))
    return result


def _number(value: float, digits: int = 4) -> str:
    return "—" if not math.isfinite(value) else f"{value:.{digits}g}"


def chart_table(chart: list[Curve], setting: str, unit: str) -> str:
    """Markdown: the bollard figures, zero-thrust J and peak η₀ per setting, then every point."""
    lines = [f"| {setting} [{unit}] | K_T(J=0) | 10 K_Q(J=0) | FM | T/P (J=0) [N/kW] "
             "| J(K_T=0) | η₀ max | J at η₀ max |", "|" + " --- |" * 8]
    for curve in chart:
        bollard = np.flatnonzero(curve.J == 0.0)
        k = int(bollard[0]) if bollard.size else None
        pick = (lambda a: float(a[k])) if k is not None else (lambda a: math.nan)
        per_power = pick(curve.thrust) / pick(curve.power) * 1e3
        eta, j_eta = curve.peak_efficiency()
        lines.append(f"| {curve.setting:g} | {_number(pick(curve.KT))} "
                     f"| {_number(10 * pick(curve.KQ))} | {_number(pick(curve.FM), 3)} "
                     f"| {_number(per_power, 3)} | {_number(curve.zero_thrust_J(), 3)} "
                     f"| {_number(eta, 3)} | {_number(j_eta, 3)} |")
    lines += ["", f"| {setting} [{unit}] | J | K_T | 10 K_Q | η₀ |", "|" + " --- |" * 5]
    for curve in chart:
        for j, kt, kq, eta in zip(curve.J, curve.KT, curve.KQ, curve.eta0):
            lines.append(f"| {curve.setting:g} | {j:.4g} | {kt:.5f} | {10 * kq:.5f} "
                         f"| {eta:.4f} |")
    return "\n".join(lines) + "\n"


def plot_chart(chart: list[Curve], setting: str, unit: str, png: Path, title: str = "") -> Path:
    """K_T (solid), 10 K_Q (dashed) and η₀ (dotted) against J, one colour per setting; each
    curve drawn to the first point past zero thrust, η₀ only where there is thrust; the peak η₀
    marked."""
    from ccpp_cosim.sweep.plots import plt, save_figure

    fig, ax = plt.subplots(figsize=(8.0, 5.6))
    colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.9, max(len(chart), 1)))
    top = 0.0
    for colour, curve in zip(colours, chart):
        below = np.flatnonzero(curve.KT <= 0.0)
        end = int(below[0]) + 1 if below.size else len(curve.J)
        thrusting = curve.KT > 0.0
        ax.plot(curve.J[:end], curve.KT[:end], "-", color=colour,
                label=f"{curve.setting:g} {unit}")
        ax.plot(curve.J[:end], 10 * curve.KQ[:end], "--", color=colour)
        ax.plot(curve.J[thrusting], curve.eta0[thrusting], ":", color=colour, lw=2)
        eta, j_eta = curve.peak_efficiency()
        if math.isfinite(eta):
            ax.plot([j_eta], [eta], "o", color=colour, ms=4)
        top = max(top, float(np.nanmax(np.r_[curve.KT[:end], 10 * curve.KQ[:end],
                                              curve.eta0[thrusting], 0.0])))
    ax.set_ylim(0.0, 1.08 * top if top > 0 else 1.0)
    ax.set_xlim(left=0.0)
    ax.set_xlabel("advance ratio J = V_A/(nD) [1]")
    ax.set_ylabel("K_T (—), 10·K_Q (– –), η₀ (···) [1]")
    ax.grid(True, alpha=0.3)
    ax.legend(title=setting.split(".")[-1], fontsize=8, title_fontsize=8, loc="upper right")
    ax.set_title(title or "open-water chart")
    return save_figure(fig, png)


def write_chart(spec: SweepSpec, columns: dict[str, np.ndarray], out_dir: Path,
                units: dict[str, str] | None = None) -> list[Path]:
    """The chart (PNG) and its table (Markdown) of an open-water sweep; [] if it is none."""
    found = chart_axes(spec)
    if found is None:
        return []
    advance, setting, names = found
    chart = curves(columns, advance, setting, names)
    if not chart:
        return []
    unit = (units or {}).get(setting, "deg" if "collective" in setting else "1")
    out_dir = Path(out_dir)
    table = out_dir / f"{spec.name}-chart.md"
    table.parent.mkdir(parents=True, exist_ok=True)
    table.write_text(f"# {spec.name}: open-water chart\n\n{spec.description}\n\n"
                     + chart_table(chart, setting, unit), encoding="utf-8")
    png = plot_chart(chart, setting, unit, out_dir / f"{spec.name}-chart.png",
                     f"{spec.name}: open-water chart")
    return [png, table]
