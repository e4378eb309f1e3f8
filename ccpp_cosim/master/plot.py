"""PNG plots of results: one figure per plot spec, one panel per group of signals.

Every line's legend and every axis carry units; angles are drawn in degrees (a ``rad`` signal
is converted, its label says ``deg``); the system's event times are marked on time plots (a
dotted line, labelled with what the event sets); without a plot spec the signals are grouped by
unit (:func:`default_panels`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ccpp_cosim.master.results import read_results  # noqa: E402
from ccpp_cosim.master.spec import Event, PlotSpec  # noqa: E402

#: Units shown converted: (factor, unit drawn).
_SHOWN_AS = {"rad": (180.0 / np.pi, "deg")}
#: Most signals in one panel of the default plots, most panels in one figure.
PANEL_SIGNALS = 6
FIGURE_PANELS = 6


def shown(values: np.ndarray, unit: str | None) -> tuple[np.ndarray, str]:
    """A signal as drawn: (values, unit), angles in degrees, no unit as "1"."""
    factor, drawn = _SHOWN_AS.get(unit or "1", (1.0, unit or "1"))
    return values * factor, drawn


def default_panels(signals: Sequence[str], units: Sequence[str | None]
                   ) -> list[list[list[str]]]:
    """Figures of panels for signals without a plot spec: one panel per unit as drawn (angles
    in rad and deg together), in the order the units first appear, at most ``PANEL_SIGNALS``
    signals a panel (a unit with more gets several) and ``FIGURE_PANELS`` panels a figure."""
    groups: dict[str, list[str]] = {}
    for signal, unit in zip(signals, units):
        groups.setdefault(shown(np.zeros(1), unit)[1], []).append(signal)
    panels = [group[i:i + PANEL_SIGNALS] for group in groups.values()
              for i in range(0, len(group), PANEL_SIGNALS)]
    return [panels[i:i + FIGURE_PANELS] for i in range(0, len(panels), FIGURE_PANELS)]


def _mark_events(axes: Sequence[plt.Axes], events: Sequence[Event], start: float,
                 stop: float) -> None:
    """A dotted line at each event time in [start, stop], labelled on the top panel."""
    by_time: dict[float, list[str]] = {}
    for event in events:
        if start <= event.time <= stop:
            by_time.setdefault(event.time, []).append(f"{event.target[1]} = {event.value:g}"
                                                      if isinstance(event.value, (int, float))
                                                      else f"{event.target[1]} = {event.value}")
    for k, (time, labels) in enumerate(sorted(by_time.items())):
        for ax in axes:
            ax.axvline(time, color="grey", linestyle=":", linewidth=0.9)
        # staggered in three rows so that labels of close events do not overprint
        axes[0].annotate("\n".join(labels), (time, 1.0), xycoords=("data", "axes fraction"),
                         xytext=(2, -2 - 9 * (k % 3)), textcoords="offset points", va="top",
                         fontsize=6, color="dimgrey")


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
                label=f"({pairs[k]}, {pairs[k + 1]}) [{units[pairs[k]] or '1'}]", markersize=5,
                linewidth=1.2)
    ax.set_title(title or f"magnitude [{units[pairs[0]] or '1'}] against direction")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), fontsize="small")
    return _save(fig, out_png)


def plot_signals(csv_path: Path, panels: Sequence[Sequence[str]], out_png: Path,
                 title: str = "", window: tuple[float, float] | None = None,
                 events: Sequence[Event] = ()) -> Path:
    """Plot groups of signals against time (optionally over ``window`` [s] only), each line
    labelled with its unit, each panel's axis with its units, angles in degrees, ``events``
    marked; missing signals raise KeyError naming them."""
    return _save(signals_figure(csv_path, panels, title, window, events), out_png)


def signals_figure(csv_path: Path, panels: Sequence[Sequence[str]], title: str = "",
                   window: tuple[float, float] | None = None,
                   events: Sequence[Event] = ()) -> plt.Figure:
    """The figure :func:`plot_signals` saves."""
    columns, units = _columns(csv_path, panels)
    fig, axes = plt.subplots(len(panels), 1, sharex=True, squeeze=False,
                             figsize=(8, 2.2 + 1.8 * len(panels)))
    time = columns["time"]
    in_window = np.ones_like(time, dtype=bool) if window is None else (
        (time >= window[0]) & (time <= window[1]))
    for ax, panel in zip(axes[:, 0], panels):
        drawn_units = []
        for signal in panel:
            values, unit = shown(columns[signal][in_window], units[signal])
            ax.plot(time[in_window], values, label=f"{signal} [{unit}]")
            drawn_units.append(unit)
        ax.set_ylabel(" | ".join(f"[{u}]" for u in dict.fromkeys(drawn_units)))
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    if events and in_window.any():
        _mark_events(list(axes[:, 0]), events, float(time[in_window][0]),
                     float(time[in_window][-1]))
    axes[-1, 0].set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    return fig


def plot_spec(csv_path: Path, plot: PlotSpec, out_png: Path,
              events: Sequence[Event] = ()) -> Path:
    """One figure of a system file's ``[[plots]]``; ``events`` (the system's) marked on time
    plots."""
    if plot.kind == "polar":
        return plot_polar(csv_path, plot.panels[0], out_png, plot.title)
    return plot_signals(csv_path, [list(p) for p in plot.panels], out_png, plot.title,
                        plot.window, events)
