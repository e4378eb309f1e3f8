"""Python API for single runs: load a system, change values, run it, read the results.

::

    from ccpp_cosim import api

    system = api.load("ccpp")                                  # built-in name or a file
    system = api.with_values(system, {"controller.speed_setpoint_rpm@0": 600.0,
                                      "bldc.mode": 0, "system.stop_time": 2.0})
    results = api.run(system)                                  # in process, into a temp dir
    results.time, results["bldc.speed_rpm"]                    # numpy arrays
    results.unit("propeller.thrust_mean")                      # "N"
    results.figure("mean", "propeller.thrust_mean", t_from=1.5)   # as a sweep's figures
    frame = results.to_dataframe()                             # pandas, if installed

A value name is what ``ccpp-cosim run --set`` takes: ``component.parameter`` (a parameter or
start value), ``component.variable@time`` (the value of the event at that time) or
``system.step`` / ``system.stop_time``; the master checks every value against its variable's
type and range before the run. This module only composes the master
(:mod:`ccpp_cosim.master`: :func:`~ccpp_cosim.master.load_system`,
:func:`~ccpp_cosim.master.spec.apply_values`, :class:`~ccpp_cosim.master.Simulation`,
:func:`~ccpp_cosim.master.read_results`) and the sweep's figure kinds
(:mod:`ccpp_cosim.sweep.figures`); bad input raises their errors, each one line naming the
item and the reason.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ccpp_cosim import systems
from ccpp_cosim.master import RunResult, Simulation, SystemSpec, load_system, read_results
from ccpp_cosim.master.errors import SystemFileError
from ccpp_cosim.master.resolve import Mode
from ccpp_cosim.master.spec import apply_values
from ccpp_cosim.sweep.figures import FIGURE_KINDS, evaluate, parse_figure

__all__ = ["Results", "load", "with_values", "run", "FIGURE_KINDS"]


def load(system: str | Path | SystemSpec | None = None) -> SystemSpec:
    """A system: a built-in system's or scenario's name (``ccpp-cosim run --list``), a system
    file (TOML), or a :class:`SystemSpec` as is; None gives the default system."""
    if isinstance(system, SystemSpec):
        return system
    return load_system(systems.resolve(None if system is None else str(system)))


def with_values(system: SystemSpec, values: Mapping[str, Any]) -> SystemSpec:
    """``system`` with ``values`` set (names as ``--set`` takes them, see the module
    docstring); a name the system does not have raises SystemFileError naming it."""
    components = {c.name for c in system.components}
    for name in values:
        owner = name.partition(".")[0]
        if "." not in name or (owner not in components and owner != "system"):
            raise SystemFileError(system.path, name, "is not 'component.variable', "
                                  "'component.variable@time' or 'system.step/stop_time' of "
                                  f"this system (components: {', '.join(sorted(components))})")
    try:
        return apply_values(system, dict(values), source="api")
    except KeyError as error:
        raise SystemFileError(system.path, str(error.args[0]), "no such event") from None


@dataclass(frozen=True)
class Results:
    """A finished run's results in memory: ``columns`` (``time`` [s] and every recorded signal,
    numpy arrays), ``units`` by signal, ``record`` (the master's :class:`RunResult`: status,
    steps, wall time, notes) and ``folder`` (the run folder, None when it was temporary)."""

    columns: dict[str, np.ndarray]
    units: dict[str, str | None]
    record: RunResult
    folder: Path | None

    @property
    def time(self) -> np.ndarray:
        """Sample times [s]."""
        return self.columns["time"]

    @property
    def signals(self) -> list[str]:
        """The recorded signals, in the order of the results file."""
        return [name for name in self.columns if name != "time"]

    def __getitem__(self, signal: str) -> np.ndarray:
        if signal not in self.columns:
            raise KeyError(f"no signal {signal!r} in the results (recorded: "
                           f"{', '.join(self.signals)})")
        return self.columns[signal]

    def unit(self, signal: str) -> str:
        """The signal's unit ("1" for none)."""
        self[signal]
        return self.units.get(signal) or "1"

    def figure(self, kind: str, signal: str, t_from: float | None = None,
               t_to: float | None = None, **options: Any) -> float:
        """One number from one signal, as a sweep's figures compute it (``kind`` one of
        :data:`FIGURE_KINDS`; ``options``: ``reference``, ``target``, ``tolerance``, ``rise``;
        ``t_from``/``t_to`` [s] the window)."""
        raw = {"signal": signal, "kind": kind, **options}
        if t_from is not None:
            raw["from"] = t_from
        if t_to is not None:
            raw["to"] = t_to
        try:
            figure = parse_figure(f"{kind}({signal})", raw)
        except ValueError as error:
            raise ValueError(f"figure {kind} of {signal}: {error}") from None
        return evaluate(figure, self.columns)

    def to_dataframe(self) -> Any:
        """The results as a pandas DataFrame indexed by time [s] (units in ``.attrs["units"]``);
        ImportError with a hint when pandas is not installed."""
        try:
            import pandas
        except ImportError:
            raise ImportError("to_dataframe needs pandas (pip install pandas); the arrays are "
                              "in Results.columns") from None
        frame = pandas.DataFrame({name: self.columns[name] for name in self.signals},
                                 index=pandas.Index(self.time, name="time"))
        frame.attrs["units"] = {name: self.unit(name) for name in self.signals}
        return frame


def run(system: str | Path | SystemSpec | None = None, values: Mapping[str, Any] | None = None,
        *, mode: Mode = "in-process", out: Path | str | None = None,
        fmu_dir: Path | None = None, progress: bool = False) -> Results:
    """Run ``system`` (as :func:`load` takes it) with ``values`` set (as :func:`with_values`)
    and return its :class:`Results`. ``mode``: "in-process" (default: the model classes, no
    FMI) or "fmu" (the FMUs, built on first use). ``out``: the run folder to write (CSV,
    ``run.json``); None runs in a temporary folder that is removed once the results are read.
    A fault raises the master's SimulationError after the run's record is written."""
    spec = load(system)
    if values:
        spec = with_values(spec, values)
    folder = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix="ccpp_api_"))
    try:
        record = Simulation(spec, mode=mode, fmu_dir=fmu_dir).run(folder, progress=progress)
        columns, units = read_results(record.csv)
    finally:
        if out is None:
            shutil.rmtree(folder, ignore_errors=True)
    return Results(columns, units, record, None if out is None else folder)
