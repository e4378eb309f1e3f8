"""PNG plots of results: one figure per plot spec, one panel per group of signals."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ccpp_cosim.master.results import read_results  # noqa: E402


def plot_signals(csv_path: Path, panels: Sequence[Sequence[str]], out_png: Path,
                 title: str = "") -> Path:
    """Plot groups of signals against time; missing signals raise KeyError naming them."""
    columns, units = read_results(csv_path)
    missing = [s for panel in panels for s in panel if s not in columns]
    if missing:
        raise KeyError(f"signals not in {csv_path}: {', '.join(missing)}")
    fig, axes = plt.subplots(len(panels), 1, sharex=True, squeeze=False,
                             figsize=(8, 2.2 + 1.8 * len(panels)))
    time = columns["time"]
    for ax, panel in zip(axes[:, 0], panels):
        for signal in panel:
            ax.plot(time, columns[signal], label=signal)
        panel_units = sorted({units[s] or "1" for s in panel})
        ax.set_ylabel(", ".join(panel_units))
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    axes[-1, 0].set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_png, dpi=110)
    plt.close(fig)
    return out_png
