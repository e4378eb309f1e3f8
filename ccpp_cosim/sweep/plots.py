"""PNG plots of a sweep table: heat maps over two swept parameters, scatter for sampled ones.

Failed runs (status ≠ ok) are left out; a heat-map cell with no successful run is blank.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ccpp_cosim.sweep.spec import SweepSpec  # noqa: E402
from ccpp_cosim.sweep.table import read_table  # noqa: E402


def _ok(columns: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    keep = columns["status"] == "ok"
    return {name: values[keep] for name, values in columns.items()}


def _save(fig: plt.Figure, png: Path) -> Path:
    png = Path(png)
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return png


def heat_map_grid(columns: dict[str, np.ndarray], x: str, y: str, figure: str
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The figure on the grid of x and y values (rows: y, columns: x) of every run, failed ones
    included; runs that share a cell (other parameters varied too) are averaged; cells without a
    successful run are NaN."""
    xs, ys = np.unique(columns[x]), np.unique(columns[y])
    total = np.zeros((len(ys), len(xs)))
    count = np.zeros((len(ys), len(xs)))
    ok = columns["status"] == "ok"
    for xv, yv, value, good in zip(columns[x], columns[y], columns[figure], ok):
        if good and np.isfinite(value):
            i, j = np.searchsorted(ys, yv), np.searchsorted(xs, xv)
            total[i, j] += value
            count[i, j] += 1
    with np.errstate(invalid="ignore"):
        return xs, ys, np.where(count > 0, total / np.maximum(count, 1), np.nan)


def _label(figure: str, units: dict[str, str] | None) -> str:
    unit = (units or {}).get(figure)
    return f"{figure} [{unit}]" if unit else figure


def plot_heat_map(table: Path | dict[str, np.ndarray], x: str, y: str, figure: str, png: Path,
                  title: str = "", units: dict[str, str] | None = None) -> Path:
    """A heat map of ``figure`` over the swept parameters ``x`` and ``y``; cells whose runs all
    failed are marked."""
    columns = read_table(table) if isinstance(table, Path) else table
    xs, ys, grid = heat_map_grid(columns, x, y, figure)
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    mesh = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis",
                     extent=(-0.5, len(xs) - 0.5, -0.5, len(ys) - 0.5))
    ax.set_xticks(range(len(xs)), [f"{v:.4g}" for v in xs], rotation=45 if len(xs) > 6 else 0)
    ax.set_yticks(range(len(ys)), [f"{v:.4g}" for v in ys])
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    fig.colorbar(mesh, ax=ax, label=_label(figure, units))
    if len(xs) * len(ys) <= 100:
        finite = grid[np.isfinite(grid)]
        middle = (finite.min() + finite.max()) / 2 if finite.size else 0.0
        for i in range(len(ys)):
            for j in range(len(xs)):
                if np.isfinite(grid[i, j]):
                    ax.text(j, i, f"{grid[i, j]:.3g}", ha="center", va="center", fontsize=7,
                            color="white" if grid[i, j] < middle else "black")
                else:
                    ax.text(j, i, "—", ha="center", va="center", fontsize=9, color="grey")
    ax.set_title(title or f"{figure} over {x} and {y}")
    return _save(fig, png)


def plot_scatter(table: Path | dict[str, np.ndarray], parameters: Sequence[str],
                 figures: Sequence[str], png: Path, title: str = "",
                 units: dict[str, str] | None = None) -> Path:
    """Each figure against each parameter (rows: figures, columns: parameters)."""
    columns = _ok(read_table(table) if isinstance(table, Path) else table)
    fig, axes = plt.subplots(len(figures), len(parameters), squeeze=False, sharex="col",
                             figsize=(2.2 + 2.8 * len(parameters), 1.2 + 2.2 * len(figures)))
    for i, figure in enumerate(figures):
        for j, parameter in enumerate(parameters):
            ax = axes[i, j]
            ax.scatter(columns[parameter], columns[figure], s=10, alpha=0.7)
            ax.grid(True, alpha=0.3)
            if i == len(figures) - 1:
                ax.set_xlabel(parameter)
            if j == 0:
                ax.set_ylabel(_label(figure, units))
    fig.suptitle(title or f"{len(columns['run_id'])} runs")
    return _save(fig, png)


def plot_lines(table: Path | dict[str, np.ndarray], x: str, figures: Sequence[str], png: Path,
               title: str = "", units: dict[str, str] | None = None) -> Path:
    """Each figure against one swept parameter."""
    columns = _ok(read_table(table) if isinstance(table, Path) else table)
    order = np.argsort(columns[x], kind="stable")
    fig, axes = plt.subplots(len(figures), 1, squeeze=False, sharex=True,
                             figsize=(6.4, 1.4 + 2.0 * len(figures)))
    for ax, figure in zip(axes[:, 0], figures):
        ax.plot(columns[x][order], columns[figure][order], "o-")
        ax.set_ylabel(_label(figure, units))
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel(x)
    fig.suptitle(title or f"figures over {x}")
    return _save(fig, png)


def plot_sweep(spec: SweepSpec, table: Path, out_dir: Path,
               units: dict[str, str] | None = None) -> list[Path]:
    """The plots that fit the sweep (its own runs only, not those of other sweeps that share the
    table): heat maps (two or more numeric grid axes of more than one
    value: the first two), lines (one axis), scatter (sampled parameters or explicit cases).
    ``units``: the figures' units (default: from ``sweep.json`` beside the table)."""
    if units is None:
        manifest = Path(table).parent / "sweep.json"
        units = (json.loads(manifest.read_text(encoding="utf-8")).get("figure_units", {})
                 if manifest.is_file() else {})
    columns = read_table(table)
    current = np.isin(columns["run_id"], [case.run_id for case in spec.runs()])
    columns = {name: values[current] for name, values in columns.items()}  # not older sweeps'
    numeric = [name for name in spec.parameters if columns[name].dtype == float]
    figures = [f.name for f in spec.figures if columns[f.name].dtype == float]
    axes = [a.name for a in spec.axes if a.name in numeric and len(a.values) > 1]
    if not figures or not (columns["status"] == "ok").any():
        return []
    out_dir = Path(out_dir)
    if spec.sampled or (spec.cases and not axes):
        return [plot_scatter(columns, numeric, figures, out_dir / f"{spec.name}-scatter.png",
                             f"{spec.name}: {int((columns['status'] == 'ok').sum())} runs",
                             units)]
    if len(axes) >= 2:
        rest = f" (mean over {', '.join(axes[2:])})" if len(axes) > 2 else ""
        return [plot_heat_map(columns, axes[0], axes[1], figure,
                              out_dir / f"{spec.name}-{figure}.png",
                              f"{spec.name}: {figure}{rest}", units) for figure in figures]
    if axes:
        return [plot_lines(columns, axes[0], figures, out_dir / f"{spec.name}-lines.png",
                           spec.name, units)]
    return []
