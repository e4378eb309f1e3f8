"""PNG plots of a sweep table: heat maps over two swept parameters, scatter for sampled ones,
lines per value of one axis (``[plots] lines_by``), the open-water chart of an open-water test.

Failed runs (status ≠ ok) are left out; a heat-map cell with no successful run is blank. Axes and
colour bars carry the units of the swept variables and of the figures.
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


def save_figure(fig: plt.Figure, png: Path) -> Path:
    """Lay out, write ``png`` (its folder made) and close ``fig``."""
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


def parameter_units(spec: SweepSpec) -> dict[str, str]:
    """The unit of every swept name (``component.variable`` or an event's
    ``component.variable@time``; ``system.step`` and ``system.stop_time`` in s), read from the
    components' variables (in process: nothing is built); names not found are left out."""
    from ccpp_cosim.master.runner import Simulation

    units: dict[str, str] = {}
    try:
        simulation = Simulation(spec.system, mode="in-process")
    except Exception:  # noqa: BLE001 — a plot without units rather than no plot
        return units
    try:
        for name in spec.parameters:
            owner, _, variable = name.split("@", 1)[0].partition(".")
            if owner == "system":
                units[name] = "s"
            elif owner in simulation.components:
                var = simulation.components[owner].variables.get(variable)
                if var is not None and var.unit:
                    units[name] = var.unit
    finally:
        simulation.close()
    return units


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
    ax.set_xlabel(_label(x, units))
    ax.set_ylabel(_label(y, units))
    fig.colorbar(mesh, ax=ax, label=_label(figure, units))
    if len(xs) * len(ys) <= 100:
        finite = grid[np.isfinite(grid)]
        middle = (finite.min() + finite.max()) / 2 if finite.size else 0.0
        scale = float(np.max(np.abs(finite))) if finite.size else 0.0
        for i in range(len(ys)):
            for j in range(len(xs)):
                if np.isfinite(grid[i, j]):
                    shown = 0.0 if abs(grid[i, j]) < 1e-9 * scale else grid[i, j]  # rounding
                    ax.text(j, i, f"{shown:.3g}", ha="center", va="center", fontsize=7,
                            color="white" if grid[i, j] < middle else "black")
                else:
                    ax.text(j, i, "—", ha="center", va="center", fontsize=9, color="grey")
    ax.set_title(title or f"{figure} over {x} and {y}")
    return save_figure(fig, png)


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
                ax.set_xlabel(_label(parameter, units))
            if j == 0:
                ax.set_ylabel(_label(figure, units))
    fig.suptitle(title or f"{len(columns['run_id'])} runs")
    return save_figure(fig, png)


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
    axes[-1, 0].set_xlabel(_label(x, units))
    fig.suptitle(title or f"figures over {x}")
    return save_figure(fig, png)


def _reference_points(reference: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x, by, value) arrays of a ``[plots] reference`` (its ``module:function`` called)."""
    import importlib

    module, _, function = reference["table"].partition(":")
    x, by, value = getattr(importlib.import_module(module), function)()
    return (np.asarray(x, dtype=float), np.asarray(by, dtype=float),
            np.asarray(value, dtype=float))


def plot_families(table: Path | dict[str, np.ndarray], x: str, by: str, figures: Sequence[str],
                  png: Path, title: str = "", units: dict[str, str] | None = None,
                  reference: dict | None = None) -> Path:
    """Each figure against ``x``, one line per value of ``by`` (averaged over other axes);
    ``reference`` ({table, figure, label}): its points drawn as markers in the colours of the
    lines with the same ``by`` value."""
    columns = read_table(table) if isinstance(table, Path) else table
    points = _reference_points(reference) if reference else None
    fig, axes = plt.subplots(len(figures), 1, squeeze=False, sharex=True,
                             figsize=(7.2, 1.6 + 2.6 * len(figures)))
    xs, values, _ = heat_map_grid(columns, x, by, figures[0])
    colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.9, max(len(values), 1)))
    for ax, figure in zip(axes[:, 0], figures):
        xs, values, grid = heat_map_grid(columns, x, by, figure)
        for colour, value, row in zip(colours, values, grid):
            ax.plot(xs, row, "-", color=colour,
                    label=f"{_label(by, None)} = {value:g} {(units or {}).get(by, '')}".rstrip())
            if points is not None and reference.get("figure") == figure:
                mine = np.isclose(points[1], value)
                ax.plot(points[0][mine], points[2][mine], "o", color=colour, ms=5, mfc="none")
        if points is not None and reference.get("figure") == figure:
            ax.plot([], [], "o", color="grey", mfc="none",
                    label=reference.get("label", "reference"))
        ax.set_ylabel(_label(figure, units))
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=7, ncol=2)
    axes[-1, 0].set_xlabel(_label(x, units))
    fig.suptitle(title or f"figures over {x}, one line per {by}")
    return save_figure(fig, png)


def plot_xy(table: Path | dict[str, np.ndarray], x: str, y: str, by: str, along: str, png: Path,
            title: str = "", units: dict[str, str] | None = None) -> Path:
    """Figure ``y`` against figure ``x``, one line per value of the axis ``by``, its points in
    the order of the axis ``along`` (e.g. thrust against side force per collective, along the
    cyclic amplitude: the reachable thrust vectors)."""
    columns = _ok(read_table(table) if isinstance(table, Path) else table)
    values = np.unique(columns[by])
    colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.9, max(len(values), 1)))
    fig, ax = plt.subplots(figsize=(6.8, 5.2))
    for colour, value in zip(colours, values):
        rows = columns[by] == value
        order = np.argsort(columns[along][rows], kind="stable")
        ax.plot(columns[x][rows][order], columns[y][rows][order], "o-", color=colour, ms=3,
                label=f"{by} = {value:g} {(units or {}).get(by, '')}".rstrip())
    ax.set_xlabel(_label(x, units))
    ax.set_ylabel(_label(y, units))
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(title or f"{y} against {x} along {along}")
    return save_figure(fig, png)


def plot_sweep(spec: SweepSpec, table: Path, out_dir: Path,
               units: dict[str, str] | None = None) -> list[Path]:
    """The plots that fit the sweep (its own runs only, not those of other sweeps that share the
    table): heat maps (two or more numeric grid axes of more than one
    value: the first two), lines (one axis), scatter (sampled parameters or explicit cases);
    with ``[plots] lines_by`` each figure's lines per value of that axis; for an open-water test
    its chart and table (:mod:`ccpp_cosim.sweep.open_water_chart`).
    ``units``: the figures' units (default: from ``sweep.json`` beside the table); the swept
    variables' units are read from the components."""
    from ccpp_cosim.sweep.open_water_chart import write_chart

    if units is None:
        manifest = Path(table).parent / "sweep.json"
        units = (json.loads(manifest.read_text(encoding="utf-8")).get("figure_units", {})
                 if manifest.is_file() else {})
    units = {**parameter_units(spec), **units}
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
    written = write_chart(spec, columns, out_dir, units)
    if len(axes) >= 2:
        rest = f" (mean over {', '.join(axes[2:])})" if len(axes) > 2 else ""
        written += [plot_heat_map(columns, axes[0], axes[1], figure,
                                  out_dir / f"{spec.name}-{figure}.png",
                                  f"{spec.name}: {figure}{rest}", units) for figure in figures]
        by = spec.plots.get("lines_by")
        if by in axes:
            x = next(a for a in axes if a != by)
            written.append(plot_families(columns, x, by, figures,
                                         out_dir / f"{spec.name}-lines.png", spec.name, units,
                                         spec.plots.get("reference")))
            if "xy" in spec.plots:
                fx, fy = spec.plots["xy"]
                written.append(plot_xy(columns, fx, fy, by, x, out_dir / f"{spec.name}-xy.png",
                                       f"{spec.name}: {fy} against {fx} along {x}", units))
        return written
    if axes:
        return written + [plot_lines(columns, axes[0], figures,
                                     out_dir / f"{spec.name}-lines.png", spec.name, units)]
    return written
