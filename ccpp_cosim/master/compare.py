"""Runs side by side: the signals they share, overlaid, their differences to the first run, and
a table of summary figures (mean, RMS and largest difference, settling time).

A run is a run folder (``run.json`` and its CSV; ``out/<system>/latest`` too) or a results CSV.
Signals are matched by name (``controller.v_ref`` in a simulated and a HIL run); the other runs
are interpolated linearly onto the first run's times, over the time the runs share. The figures
are those of the sweeps (:mod:`ccpp_cosim.sweep.figures`): the time mean, the 2 % settling time
to the run's own final value, and the RMS and largest difference to the first run.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ccpp_cosim.master.errors import ResultsError
from ccpp_cosim.master.records import resolve_run
from ccpp_cosim.master.results import read_results
from ccpp_cosim.sweep.figures import Figure, evaluate

REFERENCE = "__reference__"


@dataclass
class Run:
    label: str
    csv: Path
    columns: dict[str, np.ndarray]
    units: dict[str, str | None]


@dataclass(frozen=True)
class Summary:
    """One signal of one run: its figures, and its differences to the first run."""

    signal: str
    run: str
    mean: float
    settling_time: float
    rms_difference: float
    max_difference: float


def load_runs(references: Sequence[str | Path]) -> list[Run]:
    runs = []
    for reference in references:
        csv, record = resolve_run(reference)
        columns, units = read_results(csv)
        label = Path(reference).name
        if label == "latest" and Path(reference).is_symlink():
            label = Path(reference).resolve().name
        runs.append(Run(label if record or Path(reference).is_dir() else csv.stem, csv,
                        columns, units))
    labels = [run.label for run in runs]
    for k, run in enumerate(runs):  # two runs of the same name: number them
        if labels.count(run.label) > 1:
            run.label = f"{run.label} ({k + 1})"
    return runs


def common_signals(runs: Sequence[Run], wanted: Sequence[str] | None = None) -> list[str]:
    """The numeric signals every run recorded (in the first run's order), or ``wanted``."""
    numeric = lambda run: {name for name, column in run.columns.items()  # noqa: E731
                           if name != "time" and column.dtype != object}
    shared = set.intersection(*(numeric(run) for run in runs))
    if wanted:
        missing = [s for s in wanted if s not in shared]
        if missing:
            raise ResultsError(", ".join(missing), "not a numeric signal of every run (shared: "
                               f"{', '.join(sorted(shared)) or 'none'})")
        return list(wanted)
    if not shared:
        raise ResultsError(", ".join(run.label for run in runs), "the runs share no signal")
    return [name for name in runs[0].columns if name in shared]


def _on_reference_times(run: Run, reference: Run, signal: str) -> tuple[np.ndarray, np.ndarray]:
    """The first run's times that ``run`` covers (a mask), and ``run``'s signal at them."""
    t_ref = reference.columns["time"]
    t = run.columns["time"]
    inside = (t_ref >= t[0] - 1e-12) & (t_ref <= t[-1] + 1e-12)
    return inside, np.interp(t_ref[inside], t, run.columns[signal])


def summarise(runs: Sequence[Run], signals: Sequence[str]) -> list[Summary]:
    reference = runs[0]
    rows = []
    for signal in signals:
        for run in runs:
            mean = evaluate(Figure("mean", "mean", signal), run.columns)
            settling = evaluate(Figure("settling", "settling_time", signal), run.columns)
            inside, values = _on_reference_times(run, reference, signal)
            if inside.sum() < 2:
                rms = largest = math.nan
            else:
                shared = {"time": reference.columns["time"][inside], signal: values,
                          REFERENCE: reference.columns[signal][inside]}
                rms = evaluate(Figure("rms", "rms_error", signal, REFERENCE), shared)
                largest = evaluate(Figure("max", "max_error", signal, REFERENCE), shared)
            rows.append(Summary(signal, run.label, mean, settling, rms, largest))
    return rows


def _cell(value: float) -> str:
    return "—" if math.isnan(value) else f"{value:.10g}"


def table_markdown(rows: Sequence[Summary], units: dict[str, str | None]) -> str:
    lines = ["| signal | run | mean | settling time [s] | RMS difference | largest difference |",
             "| --- | --- | --- | --- | --- | --- |"]
    for row in rows:
        unit = f" [{units.get(row.signal)}]" if units.get(row.signal) else ""
        lines.append(f"| {row.signal}{unit} | {row.run} | {_cell(row.mean)} | "
                     f"{_cell(row.settling_time)} | {_cell(row.rms_difference)} | "
                     f"{_cell(row.max_difference)} |")
    return "\n".join(lines) + "\n"


def plot_comparison(runs: Sequence[Run], signals: Sequence[str], out_dir: Path,
                    per_figure: int = 3) -> list[Path]:
    """Per signal: the runs overlaid, and below it each run's difference to the first."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pngs = []
    reference = runs[0]
    for start in range(0, len(signals), per_figure):
        group = signals[start:start + per_figure]
        fig, axes = plt.subplots(2 * len(group), 1, sharex=True, squeeze=False,
                                 figsize=(8, 1.2 + 2.6 * len(group)))
        for j, signal in enumerate(group):
            unit = reference.units.get(signal) or "1"
            top, bottom = axes[2 * j, 0], axes[2 * j + 1, 0]
            for run in runs:
                top.plot(run.columns["time"], run.columns[signal], label=run.label, linewidth=1)
            for run in runs[1:]:
                inside, values = _on_reference_times(run, reference, signal)
                bottom.plot(reference.columns["time"][inside],
                            values - reference.columns[signal][inside],
                            label=f"{run.label} − {reference.label}", linewidth=1)
            top.set_ylabel(f"{signal}\n[{unit}]", fontsize="small")
            bottom.set_ylabel(f"difference\n[{unit}]", fontsize="small")
            for ax in (top, bottom):
                ax.grid(True, alpha=0.3)
                ax.legend(loc="best", fontsize="x-small")
        axes[-1, 0].set_xlabel("time [s]")
        fig.tight_layout()
        png = out_dir / f"compare-{start // per_figure + 1}.png"
        try:
            fig.savefig(png, dpi=110)
        except OSError as error:
            raise ResultsError.from_os_error(error, png) from None
        finally:
            plt.close(fig)
        pngs.append(png)
    return pngs
