"""The co-simulation master: initialise a system along its connection graph, then step it.

One run: components are created (FMUs through fmpy, or model classes in process), every
connection is checked, parameters and start values are applied, initialisation propagates
outputs along the connection graph, then the system steps at a fixed communication step in
Jacobi or Gauss–Seidel order, each component at a multiple of the base step (the last step cut
to land on the stop time when every component can take a shorter step). Results go to a CSV
as the run goes (:mod:`ccpp_cosim.master.results`); a fault stops the run with one message naming
component, variable and time, an FMU that asks to end the run ends it cleanly, and SIGINT or
SIGTERM stops it between steps (:mod:`ccpp_cosim.master.interrupts`) — each after the rows up
to the last completed step are on disk, with the outcome in ``run.json``.
"""

from __future__ import annotations

import json
import math
import time as _time
from datetime import datetime, timezone
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from tqdm import tqdm

from ccpp_cosim.master import interrupts
from ccpp_cosim.master.components import (BUS_TYPES, NUMPY_TYPES, Binding, Component,
                                          FmuComponent, VarInfo)
from ccpp_cosim.master.errors import (ConnectionCheckError, MasterError, ResultsError,
                                      SimulationError, SimulationInterrupted, SimulationTerminated)
from ccpp_cosim.master.finite import all_finite
from ccpp_cosim.master.graph import check_connections, conversions, gauss_seidel_order
from ccpp_cosim.master.native_step import NativeBatch, load_stepper
from ccpp_cosim.master.records import run_record
from ccpp_cosim.master.resolve import Mode, make_component
from ccpp_cosim.master.results import ResultWriter
from ccpp_cosim.master.spec import Algorithm, Event, SystemSpec
from ccpp_cosim.master.values import check_values, missing_parameters


class Pacer(Protocol):
    """Wall-clock pacing for hardware in the loop (ccpp_cosim.hw.pacing.WallClockPacer)."""

    def start(self) -> None: ...

    def wait(self, t: float) -> float:
        """Block until the wall-clock deadline of simulated time ``t`` [s]; return lateness."""

    def report(self) -> Any:
        """Overruns, worst lateness and jitter; a dataclass with ``as_dict()``."""


@dataclass
class RunResult:
    system: str
    mode: str
    algorithm: str
    csv: Path
    steps: int
    end_time: float
    wall_time: float
    signals: list[str]
    status: str = "ok"
    message: str = ""
    pacing: dict[str, Any] = field(default_factory=dict)
    start_time: float = 0.0
    #: Wall time [s] of the initialisation (loading the components, compiling their kernels on
    #: a machine's first run, initialisation mode), included in ``wall_time``.
    init_time: float = 0.0
    #: What the run did that a reader of its results should know (unit conversions).
    notes: list[str] = field(default_factory=list)
    parquet: Path | None = None

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall second, initialisation included."""
        simulated = self.end_time - self.start_time
        return simulated / self.wall_time if self.wall_time > 0 else math.inf

    @property
    def stepping_real_time_factor(self) -> float:
        """Simulated seconds per wall second of the stepping alone."""
        stepping = self.wall_time - self.init_time
        return (self.end_time - self.start_time) / stepping if stepping > 0 else math.inf


def _start_value(var: VarInfo) -> float | int | str:
    start = var.start
    if var.type == "Real":
        return float(start) if start is not None else 0.0
    if var.type == "Boolean":
        return int(start in (True, 1, "1", "true", "True"))
    if var.type == "String":
        return "" if start is None else str(start)
    return int(start) if start is not None else 0


def _bus_value(var: VarInfo, value: Any) -> float | int | str:
    if var.type == "Real":
        return float(value)
    return value if var.type == "String" else int(value)


def steps_to_stop(system: SystemSpec, components: dict[str, Component]) -> tuple[
        int, float | None, str | None]:
    """(steps, cut last step or None, problem or None): the stop time is reached in whole steps,
    or by a shorter last step where every component can take one."""
    h, t0, stop = system.step, system.start_time, system.stop_time
    span = (stop - t0) / h
    whole = math.floor(span + 1e-9)
    if abs(span - round(span)) <= 1e-9 * max(1.0, span):
        return max(1, int(round(span))), None, None
    fixed = [name for name, c in components.items() if not c.variable_step]
    if not fixed:
        return whole + 1, stop - (t0 + whole * h), None
    nearest = t0 + max(1, round(span)) * h
    where = system.origins.get("system.stop_time", f"{system.path}: system.stop_time"
                               if system.path else "system.stop_time")
    return whole + 1, None, (
        f"{where}: {stop:g} s is not a whole number of {h:g} s steps from {t0:g} s, and "
        f"{', '.join(fixed)} cannot take a shorter last step "
        f"(canHandleVariableCommunicationStepSize is false); the nearest stop time it "
        f"reaches is {nearest:.12g} s")


class Simulation:
    """A system made ready to run: components created, everything checked, buses laid out."""

    def __init__(self, system: SystemSpec, mode: Mode = "fmu", fmu_dir: Path | None = None,
                 algorithm: Algorithm | None = None,
                 components: dict[str, Component] | None = None,
                 external_inputs: frozenset[tuple[str, str]] = frozenset()) -> None:
        """``external_inputs``: unconnected inputs that the caller sets between steps
        (:meth:`set_input`); the other unconnected inputs without events are constants, set
        once before initialisation and not again at every step."""
        self.system = system
        self._external = external_inputs
        self.mode = mode
        self.algorithm: Algorithm = algorithm or system.algorithm
        self.components: dict[str, Component] = {}
        try:
            for spec in system.components:
                given = (components or {}).get(spec.name)
                self.components[spec.name] = given or make_component(spec, system, mode, fmu_dir)
            source = str(system.path) if system.path else ""
            plotted = [(system.origins.get(f"plots[{k}]", f"{source}: plots[{k}]" if source
                                           else f"plots[{k}]"), signal)
                       for k, plot in enumerate(system.plots)
                       for panel in plot.panels for signal in panel]
            problems = missing_parameters(system, self.components)
            problems += check_connections(self.components, system.connections, system.events,
                                          system.outputs, plotted, source)
            self.system, value_problems = check_values(system, self.components)
            problems += value_problems
            self._n_steps, self._cut, stop_problem = steps_to_stop(system, self.components)
            problems += [stop_problem] if stop_problem else []
            if problems:
                raise ConnectionCheckError(problems)
            self.conversions = conversions(self.components, system.connections)
            self._layout()
            if self._cut is not None:
                self.notes.append(f"last step shortened to {self._cut:.9g} s to end at the stop "
                                  f"time {system.stop_time:.9g} s")
        except BaseException:
            self.close()
            raise

    # Buses: every output has a slot of its type; a connected input shares its source's slot
    # (or has its own, where the connection converts units), an unconnected input has a slot of
    # its own (its start value, changed by events).
    def _layout(self) -> None:
        system = self.system
        counts = dict.fromkeys(BUS_TYPES, 0)
        self.slot: dict[tuple[str, str], tuple[str, int]] = {}
        initial: dict[str, list[Any]] = {kind: [] for kind in BUS_TYPES}

        def allocate(key: tuple[str, str], var: VarInfo, value: Any) -> None:
            self.slot[key] = (var.type, counts[var.type])
            counts[var.type] += 1
            initial[var.type].append(_bus_value(var, value))

        # With the recorded signals named, only the outputs that something uses are read each
        # step (an FMU's get costs per value); without, every output is recorded and read.
        needed: set[tuple[str, str]] | None = None
        if system.outputs:
            needed = {c.source for c in system.connections}
            needed |= {tuple(signal.split(".", 1)) for signal in system.outputs}
            needed |= {tuple(signal.split(".", 1)) for plot in system.plots
                       for panel in plot.panels for signal in panel}
        for name, component in self.components.items():
            for var in component.variables.values():
                if (var.causality == "output" and var.type in BUS_TYPES
                        and (needed is None or (name, var.name) in needed)):
                    allocate((name, var.name), var, _start_value(var))
        sources = {c.target: c for c in system.connections}
        converted: dict[str, list[tuple[int, int, float, float]]] = {}
        for spec in system.components:
            component = self.components[spec.name]
            for var in component.variables.values():
                key = (spec.name, var.name)
                if var.causality != "input" or var.type not in BUS_TYPES:
                    continue
                connection = sources.get(key)
                if connection is not None and connection not in self.conversions:
                    self.slot[key] = self.slot[connection.source]
                elif connection is not None:
                    scale, offset = self.conversions[connection]
                    source_slot = self.slot[connection.source][1]
                    allocate(key, var, initial["Real"][source_slot] * scale + offset)
                    converted.setdefault(spec.name, []).append(
                        (source_slot, self.slot[key][1], scale, offset))
                else:
                    value = {**spec.parameters, **spec.start}.get(var.name, _start_value(var))
                    allocate(key, var, value)
        self.buses = {kind: np.array(initial[kind], dtype=NUMPY_TYPES[kind])
                      for kind in BUS_TYPES}
        self._converters = {name: tuple(np.array(column, dtype=dtype) for column, dtype in
                                        zip(zip(*rows), (np.intp, np.intp, float, float)))
                            for name, rows in converted.items()}
        changing = set(sources) | {e.target for e in system.events} | set(self._external)
        for name, component in self.components.items():
            inputs = {kind: [] for kind in BUS_TYPES}
            outputs = {kind: [] for kind in BUS_TYPES}
            for var in component.variables.values():
                key = (name, var.name)
                if key not in self.slot or var.causality not in ("input", "output"):
                    continue
                if var.causality == "output":
                    outputs[var.type].append(var)
                elif key in changing:  # a constant one got its value by set_values
                    inputs[var.type].append(var)
            slots = lambda groups: {kind: np.array([self.slot[(name, v.name)][1]  # noqa: E731
                                                    for v in groups[kind]], dtype=np.intp)
                                    for kind in BUS_TYPES}
            component.bind(Binding(inputs, slots(inputs), outputs, slots(outputs)), self.buses)

        recorded = list(system.outputs) or [
            f"{name}.{var.name}" for name, component in self.components.items()
            for var in component.variables.values()
            if var.causality == "output" and var.type in BUS_TYPES]
        if system.outputs:  # a plotted signal is recorded with the named ones
            recorded += list(dict.fromkeys(signal for plot in system.plots
                                           for panel in plot.panels for signal in panel
                                           if signal not in system.outputs))
        self.recorded = recorded
        self.recorded_units = []
        self.recorded_columns: list[tuple[str, int]] = []
        for signal in recorded:
            component, _, variable = signal.partition(".")
            self.recorded_columns.append(self.slot[(component, variable)])
            self.recorded_units.append(self.components[component].variables[variable].unit)
        unit = lambda end: self.components[end[0]].variables[end[1]].unit  # noqa: E731
        self.notes = [f"unit conversion {c}: {unit(c.source)} -> {unit(c.target)}, "
                      f"x {scale:.12g} + {offset:.12g}"
                      for c, (scale, offset) in self.conversions.items()]

    def _convert_inputs(self, name: str) -> None:
        source, target, scale, offset = self._converters[name]
        real = self.buses["Real"]
        real[target] = real[source] * scale + offset

    def _apply_event(self, event: Event, time: float) -> None:
        component, variable = event.target
        var = self.components[component].variables[variable]
        if var.causality == "input":
            kind, index = self.slot[event.target]
            self.buses[kind][index] = event.value
        else:
            self.components[component].set_values({variable: event.value})

    def _check_finite(self, time: float) -> None:
        real = self.buses["Real"]
        if real.size and not all_finite(real):
            for component in self.components.values():
                component.check_finite(self.buses, time)

    @property
    def n_steps(self) -> int:
        """Communication steps to the stop time (the last one shorter where it is cut)."""
        return self._n_steps

    def initialize(self) -> None:
        """Apply parameters and start values, then initialise along the connection graph."""
        system = self.system
        names = list(self.components)
        order = gauss_seidel_order(names, system.connections)
        specs = {spec.name: spec for spec in system.components}
        self._stepping = [(self.components[name], specs[name].rate,
                           specs[name].rate * system.step, name in self._converters)
                          for name in (order if self.algorithm == "gauss-seidel" else names)]
        self._longest_rate = max(rate for _, rate, _, _ in self._stepping)
        self._single_rate = self._longest_rate == 1
        self._plain = [(c.write_inputs, c.do_step, c.read_outputs, rate_h,
                        c.name if converts else None)
                       for c, _, rate_h, converts in self._stepping]
        self._h, self._t0, self._real = system.step, system.start_time, self.buses["Real"]
        #: The components stepped by one native call each common step, per batch.
        self.native_batches: list[tuple[str, ...]] = []
        #: The native batch that ends the common step, where one does (it can record it).
        self._last_batch: NativeBatch | None = None
        self._plan = self._native_plan()
        self._common = (self._run_plan if self._plan is not None else
                        self._run_plain if self._single_rate and self.algorithm == "gauss-seidel"
                        else None)
        self._events = list(system.events)
        self.ended: SimulationTerminated | None = None
        for spec in system.components:
            component = self.components[spec.name]
            component.setup(system.start_time, system.stop_time)
            values = {**spec.parameters, **spec.start}
            if values:
                component.set_values(values)
        for component in self.components.values():
            component.enter_initialization()
        for name in order:
            component = self.components[name]
            if name in self._converters:
                self._convert_inputs(name)
            component.write_inputs(self.buses, system.start_time)
            component.exit_initialization(system.start_time)
            component.read_outputs(self.buses, system.start_time)
        self._check_finite(system.start_time)

    def _native_plan(self) -> list[Callable[[float, float], SimulationTerminated | None]] | None:
        """The common step (one rate, full length) as native batches of consecutive FMUs
        (:mod:`ccpp_cosim.master.native_step`) between Python steps of the other components,
        in stepping order; None where no FMU can be batched (or Jacobi mixes in others)."""
        if not self._single_rate:
            return None
        batchable = [isinstance(c, FmuComponent) and c.batchable for c, _, _, _ in self._stepping]
        jacobi = self.algorithm == "jacobi"
        if not any(batchable) or (jacobi and not all(batchable)):
            return None
        step = load_stepper()
        if step is None:
            return None
        plan: list[Callable[[float, float], SimulationTerminated | None]] = []
        members: list[tuple[FmuComponent, float, Any]] = []

        def batch_members() -> None:
            if members:
                batch = NativeBatch(step, members, self.buses, jacobi)
                plan.append(batch.run)
                self.native_batches.append(tuple(c.name for c in batch.components))
                self._last_batch = batch
                members.clear()

        for (component, _, dt, converts), native in zip(self._stepping, batchable):
            if native:
                assert isinstance(component, FmuComponent)
                members.append((component, dt, self._converters.get(component.name)))
            else:
                batch_members()
                plan.append(self._python_step(component, dt, converts))
                self._last_batch = None
        batch_members()
        return plan

    def _python_step(self, component: Component, dt: float, converts: bool
                     ) -> Callable[[float, float], SimulationTerminated | None]:
        write, do_step, read, buses = (component.write_inputs, component.do_step,
                                       component.read_outputs, self.buses)
        name = component.name if converts else None

        def run(time: float, after: float) -> SimulationTerminated | None:
            if name is not None:
                self._convert_inputs(name)
            write(buses, time)
            ended = do_step(time, dt)
            read(buses, after)
            return ended
        return run

    def advance(self, k: int, n_steps: int | None = None) -> float:
        """Take base step ``k`` (from t0 + k·h) and return the time reached; components with a
        rate step when k is a multiple of it (their last step is cut at ``n_steps``, and the
        run's last step at the stop time). An FMU that asks to end the run is noted in
        ``ended``; the others finish the step."""
        h = self._h
        time = self._t0 + k * h
        events = self._events
        if events and events[0].time <= time + 1e-9 * h:
            self._apply_events(time)
        if n_steps is None:
            n_steps = self._n_steps
        if self._common is not None and k + self._longest_rate < n_steps:
            self._common(time, time + h)
            reached = self._t0 + (k + 1) * h
        else:
            reached = self._general_step(k, n_steps, time)
        if not all_finite(self._real):
            self._check_finite(reached)
        return reached

    def _apply_events(self, time: float) -> None:
        events, h = self._events, self._h
        while events and events[0].time <= time + 1e-9 * h:
            self._apply_event(events.pop(0), time)

    def _run_plan(self, time: float, after: float) -> None:
        """The common step with FMUs batched natively (:meth:`_native_plan`)."""
        for run in self._plan:
            if (ended := run(time, after)) is not None:
                self._note_end(ended)

    def _run_plain(self, time: float, after: float) -> None:
        """The common Gauss–Seidel step: every component, full length, one call at a time."""
        buses = self.buses
        for write, do_step, read, dt, name in self._plain:
            if name is not None:
                self._convert_inputs(name)
            write(buses, time)
            if (ended := do_step(time, dt)) is not None:
                self._note_end(ended)
            read(buses, after)

    def _general_step(self, k: int, n_steps: int, time: float) -> float:
        """A step of Jacobi, of several rates or near the end (cut steps); the time reached."""
        system, h, buses = self.system, self._h, self.buses
        last = k + 1 == n_steps
        cut = self._cut if n_steps == self._n_steps else None
        near_end = k + self._longest_rate >= n_steps
        if self.algorithm == "jacobi":
            active = [(component, self._length(k, rate, n_steps, time, cut) if near_end
                       else rate_h, converts)
                      for component, rate, rate_h, converts in self._stepping if k % rate == 0]
            for component, _, converts in active:
                if converts:
                    self._convert_inputs(component.name)
                component.write_inputs(buses, time)
            for component, dt, _ in active:
                if (ended := component.do_step(time, dt)) is not None:
                    self._note_end(ended)
            for component, rate, _, _ in self._stepping:
                if (k + 1) % rate == 0 or last:
                    component.read_outputs(buses, time + h)
        else:
            for component, rate, rate_h, converts in self._stepping:
                if k % rate == 0:
                    if converts:
                        self._convert_inputs(component.name)
                    component.write_inputs(buses, time)
                    dt = self._length(k, rate, n_steps, time, cut) if near_end else rate_h
                    if (ended := component.do_step(time, dt)) is not None:
                        self._note_end(ended)
                if (k + 1) % rate == 0 or last:
                    component.read_outputs(buses, time + h)
        return system.stop_time if (last and cut is not None) else self._t0 + (k + 1) * h

    def _length(self, k: int, rate: int, n_steps: int, time: float, cut: float | None) -> float:
        """A component's step near the end: cut at the last base step, or at the stop time."""
        if cut is not None and k + rate >= n_steps:
            return self.system.stop_time - time
        return min(rate, n_steps - k) * self.system.step

    def _note_end(self, ended: SimulationTerminated) -> None:
        if self.ended is None:
            self.ended = ended

    def value(self, component: str, variable: str) -> float:
        """The current value of an input or output on the buses."""
        kind, index = self.slot[(component, variable)]
        return float(self.buses[kind][index])

    def set_input(self, component: str, variable: str, value: float) -> None:
        """Set an input that no connection drives (its bus slot) before the next step."""
        kind, index = self.slot[(component, variable)]
        self.buses[kind][index] = value

    def _full_rate_steps(self) -> tuple[int, int]:
        """The completed-step counts whose rows [outputs] full_rate writes whatever the
        decimation ((1, 0): none)."""
        window = self.system.full_rate
        if window is None:
            return 1, 0
        h, t0 = self.system.step, self.system.start_time
        return (max(1, math.ceil((window[0] - t0) / h - 1e-9)),
                math.floor((window[1] - t0) / h + 1e-9))

    def run(self, out_dir: Path, progress: bool = True, pacer: Pacer | None = None,
            on_step: Callable[[float], None] | None = None, parquet: bool = False) -> RunResult:
        """Run to the stop time, writing ``<out_dir>/<system name>.csv`` and ``run.json``
        (and ``<system name>.parquet`` with ``parquet``, which needs pyarrow).

        Ends with status "ok"; "terminated" when an FMU asked to end the run (rows up to its
        last completed step); raises SimulationInterrupted on SIGINT/SIGTERM (status
        "interrupted") and SimulationError on a fault (status "error"), each after the rows
        up to the last completed step are on disk and ``run.json`` is written."""
        system = self.system
        out_dir = Path(out_dir)
        started = datetime.now(timezone.utc)
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            self.close()
            raise ResultsError.from_os_error(error, out_dir) from None
        csv_path = out_dir / f"{system.name}.csv"
        n_steps = self.n_steps
        result = RunResult(system.name, self.mode, self.algorithm, csv_path, 0,
                           system.start_time, 0.0, self.recorded, start_time=system.start_time,
                           notes=list(self.notes))
        wall_start = _time.perf_counter()
        try:
            writer = ResultWriter(csv_path, self.recorded, self.recorded_units,
                                  self.recorded_columns, self.buses, parquet=parquet)
        except ResultsError:
            self.close()
            raise
        bar = tqdm(total=n_steps, unit="step", disable=not progress, mininterval=0.5,
                   desc=system.name, leave=False)
        chunk = max(1, n_steps // 200)
        time = system.start_time
        done = 0  # steps completed
        recorder: NativeBatch | None = None
        requested = interrupts.requested
        with interrupts.catching_interrupts():
            try:
                if requested():
                    raise SimulationInterrupted(time)
                self.initialize()
                writer.write(time)
                result.init_time = _time.perf_counter() - wall_start
                if pacer is not None:
                    pacer.start()
                decimation = system.decimation
                full_from, full_to = self._full_rate_steps()
                recorder = self._native_recorder(writer)
                native_until = n_steps - 1 if recorder is not None else 0  # its rows' steps
                advance, write, received = self.advance, writer.write, interrupts.received
                for k in range(n_steps):
                    try:
                        reached = advance(k, n_steps)
                    except BaseException:
                        if recorder is not None:  # a fault after the stepper recorded the step
                            recorder.unrecord(self._t0 + (k + 1) * self._h)
                        raise
                    if self.ended is not None:
                        if recorder is not None:  # recorded where another component ended it
                            recorder.unrecord(reached)
                            recorder.stop_recording()
                        result.steps, result.end_time = done, time
                        self._end_on_request(result, reached, k, writer)
                        break
                    time = reached
                    done = k + 1
                    written = (done % decimation == 0 or done == n_steps
                               or full_from <= done <= full_to)
                    if written and done > native_until:
                        if recorder is not None:
                            recorder.stop_recording()
                        write(time)
                    if on_step is not None:
                        on_step(time)
                    if pacer is not None:
                        pacer.wait(time)
                    if received:
                        if not written:
                            write(time)  # the last completed step, between decimated rows
                        raise SimulationInterrupted(time)
                    if done % chunk == 0:
                        bar.update(chunk)
            except SimulationInterrupted as error:
                result.status = "interrupted"
                result.message = f"{error} ({interrupts.signal_name() or 'SIGINT'})"
                raise
            except KeyboardInterrupt:  # outside the main thread, where no handler is installed
                result.status = "interrupted"
                result.message = f"run interrupted at t = {time:.9g} s"
                raise SimulationInterrupted(time) from None
            except MasterError as error:
                result.status, result.message = "error", str(error)
                raise
            except Exception as error:
                result.status, result.message = "error", f"{type(error).__name__}: {error}"
                raise
            finally:
                if result.status != "terminated":
                    result.steps = done
                    result.end_time = time
                bar.close()
                self.close()
                try:
                    if recorder is not None:
                        recorder.stop_recording(hand_off=False)
                    writer.close()
                except ResultsError as error:
                    if result.status in ("ok", "terminated"):
                        result.status, result.message = "error", str(error)
                        raise
                finally:
                    result.wall_time = _time.perf_counter() - wall_start
                    result.parquet = writer.parquet_path
                    if pacer is not None:
                        report = pacer.report()
                        result.pacing = (report.as_dict() if hasattr(report, "as_dict")
                                         else dict(report))
                    self._write_summary(out_dir, result, started)
        return result

    def _native_recorder(self, writer: ResultWriter) -> NativeBatch | None:
        """The native batch that records each common step it completes itself, started on
        ``writer``: where such a batch ends the common step, every step is recorded
        (decimation 1) and no String is; otherwise None (rows written from Python)."""
        batch = self._last_batch
        if (batch is None or self._plan is None or self.system.decimation != 1
                or any(kind == "String" for kind, _ in self.recorded_columns)):
            return None
        batch.record_into(writer, self._t0, self._h, 0)
        return batch

    def _end_on_request(self, result: RunResult, reached: float, k: int,
                        writer: ResultWriter) -> None:
        """An FMU asked to end the run in step k: its row is recorded if the step was completed."""
        ended = self.ended
        assert ended is not None
        h = self.system.step
        completed = ended.end_time >= reached - 1e-9 * h
        if completed:
            result.steps, result.end_time = k + 1, reached
            writer.write(reached)
        result.status = "terminated"
        result.message = (f"{ended.component} asked to end the run at t = {ended.end_time:.9g} s"
                          + ("" if completed else f" (within the step from {ended.time:.9g} s; "
                             f"the last row is at {result.end_time:.9g} s)")
                          + f": {ended.message}")

    def _write_summary(self, out_dir: Path, result: RunResult, started: datetime) -> None:
        summary = {
            "system": result.system, "mode": result.mode, "algorithm": result.algorithm,
            "status": result.status, "message": result.message, "steps": result.steps,
            "end_time_s": result.end_time, "wall_time_s": result.wall_time,
            "init_time_s": result.init_time,
            "step_s": self.system.step, "decimation": self.system.decimation,
            "csv": result.csv.name,
            "parquet": result.parquet.name if result.parquet else None,
            "pacing": result.pacing,
            "components": {name: c.kind for name, c in self.components.items()},
            "notes": result.notes,
            **run_record(self.system, self.components, started, datetime.now(timezone.utc)),
        }
        try:
            (out_dir / "run.json").write_text(json.dumps(summary, indent=2, default=str) + "\n",
                                              encoding="utf-8")
        except OSError as error:
            raise ResultsError.from_os_error(error, out_dir / "run.json") from None

    def close(self) -> None:
        for component in self.components.values():
            try:
                component.close()
            except Exception:
                pass


def run_system(system: SystemSpec, out_dir: Path, mode: Mode = "fmu",
               algorithm: Algorithm | None = None, fmu_dir: Path | None = None,
               progress: bool = False, pacer: Pacer | None = None) -> RunResult:
    """Create, check and run a system in one call."""
    return Simulation(system, mode, fmu_dir, algorithm).run(out_dir, progress, pacer)
