"""PNG plots of results: one figure per plot spec, one panel per group of signals."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ccpp_cosim.master.results import read_results  # noqa: E402
from ccpp_cosim.master.spec import PlotSpec  # noqa: E402


def _columns(csv_path: Path, panels: Sequence[Sequence[str]]) -> tuple[dict, dict]:
    columns, units = read_results(csv_path)
    missing = [s for panel in panels for s in panel if s not in columns]
    if missing:
        raise KeyError(f"signals not in {csv_path}: {', '.join(missing)}")
    return columns, units


def _save(fig: plt.Figure, out_png: Path) -> Path:
    fig.tight_layout()
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_png, dpi=110)
    plt.close(fig)
    return out_png


def plot_polar(csv_path: Path, pairs: Sequence[str], out_png: Path, title: str = "") -> Path:
    """Vectors (x, y) of consecutive signal pairs, as magnitude against direction atan2(y, x);
    the first pair is drawn as a line, the others as markers (e.g. produced vs demanded)."""
    columns, units = _columns(csv_path, [pairs])
    fig = plt.figure(figsize=(5.5, 6.3))
    ax = fig.add_subplot(projection="polar")
    for k in range(0, len(pairs), 2):
        x, y = columns[pairs[k]], columns[pairs[k + 1]]
        keep = np.hypot(x, y) > 1e-9
        ax.plot(np.arctan2(y[keep], x[keep]), np.hypot(x, y)[keep], "-" if k == 0 else "o",
                label=f"({pairs[k]}, {pairs[k + 1]})", markersize=5, linewidth=1.2)
    ax.set_title(title or f"magnitude [{units[pairs[0]] or '1'}] against direction")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), fontsize="small")
    return _save(fig, out_png)


def plot_signals(csv_path: Path, panels: Sequence[Sequence[str]], out_png: Path,
                 title: str = "", window: tuple[float, float] | None = None) -> Path:
    """Plot groups of signals against time (optionally over ``window`` [s] only); missing
    signals raise KeyError naming them."""
    columns, units = _columns(csv_path, panels)
    fig, axes = plt.subplots(len(panels), 1, sharex=True, squeeze=False,
                             figsize=(8, 2.2 + 1.8 * len(panels)))
    time = columns["time"]
    shown = np.ones_like(time, dtype=bool) if window is None else (
        (time >= window[0]) & (time <= window[1]))
    for ax, panel in zip(axes[:, 0], panels):
        for signal in panel:
            ax.plot(time[shown], columns[signal][shown], label=signal)
        panel_units = sorted({units[s] or "1" for s in panel})
        ax.set_ylabel(", ".join(panel_units))
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    axes[-1, 0].set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    return _save(fig, out_png)


def plot_spec(csv_path: Path, plot: PlotSpec, out_png: Path) -> Path:
    """One figure of a system file's ``[[plots]]``."""
    if plot.kind == "polar":
        return plot_polar(csv_path, plot.panels[0], out_png, plot.title)
    return plot_signals(csv_path, [list(p) for p in plot.panels], out_png, plot.title,
                        plot.window)
