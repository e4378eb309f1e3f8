"""One native call per communication step for a run of consecutive FMUs (``stepper.c``).

Stepping an FMU from Python costs a ctypes call for each set, doStep and get (a few µs each
with the GIL released and taken back around each); for FMUs that do little this is most of a
step. A :class:`NativeBatch` does the same calls from C, with the same buffers as the
one-call-at-a-time path of :class:`~ccpp_cosim.master.components.FmuComponent` (the values last
set, the "inputs were set" flag, outputs straight into the buses), so the two paths can
alternate within a run (the batch for the common full-length steps, Python for a cut last step)
and give bit-identical results. It works with any FMI 2.0 FMU fmpy loads: it calls the
functions fmpy found in the FMU's library.

The stepper is compiled on first use into the temp dir (``ccpp_cosim-stepper/``, keyed by a
hash of its source, compiler and headers) and called as fmpy calls an FMU, with the GIL
released: an FMU whose own threads call back into Python (a logger) while its doStep waits for
them works as under fmpy (holding the GIL through the batch measured no faster). Without a
compiler (or with ``CCPP_COSIM_STEPPER=0``) the master steps FMUs one call at a time: the same
results, slower, said in one logged line.

A status worse than Warning stops the batch where it happened; the FMU and function are named
exactly as on the Python path, and a Discard that asks to end the run is noted and the batch
resumed after it (the other FMUs finish the step).

The batch that ends the common step may also record it (:meth:`NativeBatch.record_into`): each
step it completes in one call fills the next row of the results' block, as
:meth:`~ccpp_cosim.master.results.ResultWriter.write` would, and Python sees the rows once every
64 (a flush check) and when the block is full.
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from ccpp_cosim.master.components import FmuComponent
from ccpp_cosim.master.errors import SimulationTerminated

SOURCE = Path(__file__).with_name("stepper.c")
KINDS = ("Real", "Integer", "Boolean")
FLAGS = ("-shared", "-fPIC", "-O2", "-std=gnu11", "-Wall", "-ffp-contract=off")
#: Set to 0 to step FMUs one call at a time from Python (comparisons, benchmarks).
ENVIRONMENT_SWITCH = "CCPP_COSIM_STEPPER"

_log = logging.getLogger(__name__)
_three = ctypes.c_int64 * 3
_pointers = ctypes.c_void_p * 3


class _Fmu(ctypes.Structure):
    """``ccpp_fmu`` of stepper.c."""

    _fields_ = [("component", ctypes.c_void_p),
                ("set_real", ctypes.c_void_p), ("set_integer", ctypes.c_void_p),
                ("set_boolean", ctypes.c_void_p), ("get_real", ctypes.c_void_p),
                ("get_integer", ctypes.c_void_p), ("get_boolean", ctypes.c_void_p),
                ("do_step", ctypes.c_void_p),
                ("step", ctypes.c_double),
                ("inputs_sent", ctypes.c_void_p),
                ("n_in", _three), ("in_vr", _pointers), ("in_slot", _pointers),
                ("in_values", _pointers),
                ("n_out", _three), ("out_vr", _pointers), ("out_values", _pointers),
                ("n_convert", ctypes.c_int64),
                ("convert_from", ctypes.c_void_p), ("convert_to", ctypes.c_void_p),
                ("convert_scale", ctypes.c_void_p), ("convert_offset", ctypes.c_void_p)]


class _Record(ctypes.Structure):
    """``ccpp_record`` of stepper.c."""

    _fields_ = [("times", ctypes.c_void_p), ("blocks", _pointers), ("buses", _pointers),
                ("row_bytes", _three), ("n_blocks", ctypes.c_int64), ("row", ctypes.c_int64),
                ("sync_at", ctypes.c_int64), ("start", ctypes.c_double), ("h", ctypes.c_double),
                ("step", ctypes.c_int64)]


class _Batch(ctypes.Structure):
    """``ccpp_batch`` of stepper.c."""

    _fields_ = [("fmus", ctypes.c_void_p), ("n", ctypes.c_int64), ("jacobi", ctypes.c_int64),
                ("real", ctypes.c_void_p), ("integer", ctypes.c_void_p),
                ("boolean", ctypes.c_void_p),
                ("position", ctypes.c_int64), ("kind", ctypes.c_int64), ("record", _Record)]


SYNC = -1  # stepper.c: the recorded rows are due to be seen (nothing stepped)
#: Rows between two looks at the recorded block (the flush check of ResultWriter.write).
SYNC_ROWS = 64


def stepper_cache_root() -> Path:
    """Where the compiled stepper is kept between runs (inside the temp dir)."""
    return Path(tempfile.gettempdir()) / "ccpp_cosim-stepper"


_STEP: Any = None      # the loaded ccpp_step, once loaded
_REFUSED: str | None = None  # why there is none (said once per process)


def _compiled() -> Path:
    from ccpp_cosim.export.native_loader import find_compiler, find_fmi_headers

    compiler = find_compiler()
    if compiler is None:
        raise OSError("no C compiler (gcc/cc, or $CC)")
    headers = find_fmi_headers()
    digest = hashlib.sha256(SOURCE.read_bytes())
    for part in (compiler, " ".join(FLAGS), (headers / "fmi2FunctionTypes.h").read_text()):
        digest.update(part.encode())
    folder = stepper_cache_root()
    target = folder / f"stepper-{digest.hexdigest()[:16]}.so"
    if target.is_file():
        return target
    folder.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(prefix="staging_", suffix=".so", dir=folder)
    os.close(handle)
    staging = Path(name)
    try:
        try:
            done = subprocess.run([compiler, *FLAGS, f"-I{headers}", "-o", str(staging),
                                   str(SOURCE)], capture_output=True, text=True)
        except FileNotFoundError:
            raise OSError(f"no C compiler at {compiler}") from None
        if done.returncode != 0:
            said = done.stderr.strip().splitlines()
            raise OSError(f"{compiler} failed" + (f": {said[-1]}" if said else ""))
        os.replace(staging, target)  # atomic: parallel runs (sweep workers) may race here
    finally:
        staging.unlink(missing_ok=True)
    return target


def load_stepper() -> Any:
    """The native ``ccpp_step``, or None (said once per process in a logged line)."""
    global _STEP, _REFUSED
    if os.environ.get(ENVIRONMENT_SWITCH, "1") == "0":
        return None
    if _STEP is None and _REFUSED is None:
        try:
            step = ctypes.CDLL(str(_compiled())).ccpp_step
        except Exception as error:  # whatever it is, the run goes on without the stepper
            _REFUSED = str(error)
            _log.warning("ccpp-cosim: no native stepper (%s): FMUs are stepped one call at a "
                         "time (same results, slower)", _REFUSED)
            return None
        step.argtypes = [ctypes.c_void_p, ctypes.c_double]
        step.restype = ctypes.c_int
        _STEP = step
    return _STEP


def forget_stepper() -> None:
    """Load (or refuse) the stepper afresh at the next :func:`load_stepper` (tests)."""
    global _STEP, _REFUSED
    _STEP = _REFUSED = None


def _address(function: Any) -> int | None:
    return ctypes.cast(function, ctypes.c_void_p).value if function is not None else None


def _int64(array: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(array, dtype=np.int64)


class NativeBatch:
    """Consecutive FMUs stepped by one native call: ``members`` are (component, its step [s],
    its unit conversions as (from, to, scale, offset) arrays on the Real bus, or None)."""

    def __init__(self, step: Any, members: list[tuple[FmuComponent, float, Any]],
                 buses: dict[str, np.ndarray], jacobi: bool) -> None:
        self._step = step
        self.components = [component for component, _, _ in members]
        self._steps = [dt for _, dt, _ in members]
        self._keep: list[Any] = []  # everything the C side points at stays alive with the batch
        self._fmus = (_Fmu * len(members))()
        for entry, (component, dt, conversions) in zip(self._fmus, members):
            self._fill(entry, component, dt, conversions)
        for kind in KINDS:
            if buses[kind].dtype != (np.float64 if kind == "Real" else np.int32):
                raise TypeError(f"{kind} bus of type {buses[kind].dtype}")
        self._keep.append(buses)
        self._batch = _Batch(ctypes.addressof(self._fmus), len(members), int(jacobi),
                             buses["Real"].ctypes.data, buses["Integer"].ctypes.data,
                             buses["Boolean"].ctypes.data, 0, 0)
        self._pointer = ctypes.addressof(self._batch)
        self._n = len(members)
        self._jacobi = jacobi
        self._writer: Any = None
        self._block: Any = None  # the block the C side fills (kept alive with the batch)

    def _fill(self, entry: _Fmu, component: FmuComponent, dt: float, conversions: Any) -> None:
        tables = component.exchange_tables()
        functions = tables.functions
        entry.component = tables.instance
        for field in ("set_real", "set_integer", "set_boolean", "get_real", "get_integer",
                      "get_boolean"):
            verb, kind = field.split("_")
            setattr(entry, field, _address(functions.get(f"fmi2{verb.title()}{kind.title()}")))
        entry.do_step = _address(functions["fmi2DoStep"])
        entry.step = dt
        entry.inputs_sent = ctypes.addressof(tables.inputs_sent)
        self._keep.append(tables)
        for k, kind in enumerate(KINDS):
            if kind in tables.inputs:
                vrs, slots, values = tables.inputs[kind]
                slots = _int64(slots)
                self._keep.append(slots)
                entry.n_in[k] = len(values)
                entry.in_vr[k] = ctypes.addressof(vrs)
                entry.in_slot[k] = slots.ctypes.data
                entry.in_values[k] = values.ctypes.data
            if kind in tables.outputs:
                vrs, address = tables.outputs[kind]
                entry.n_out[k] = len(vrs)
                entry.out_vr[k] = ctypes.addressof(vrs)
                entry.out_values[k] = address
        if conversions is not None:
            source, target, scale, offset = (_int64(conversions[0]), _int64(conversions[1]),
                                             np.ascontiguousarray(conversions[2], dtype=float),
                                             np.ascontiguousarray(conversions[3], dtype=float))
            self._keep += [source, target, scale, offset]
            entry.n_convert = len(source)
            entry.convert_from, entry.convert_to = source.ctypes.data, target.ctypes.data
            entry.convert_scale, entry.convert_offset = scale.ctypes.data, offset.ctypes.data

    def run(self, time: float, after: float) -> SimulationTerminated | None:
        """Exchange and step every member from ``time`` to ``after`` [s]; the first member's
        request to end the run, if one asked (the others finish the step); a fault raised."""
        status = self._step(self._pointer, time)
        return self._settle(status, time, after) if status else None

    def record_into(self, writer: Any, start: float, h: float, k: int) -> None:
        """Record every step this batch completes in one call into ``writer``'s blocks (a
        :class:`~ccpp_cosim.master.results.ResultWriter` recording no String), after the rows
        it holds, until :meth:`stop_recording`: the next step is step ``k`` of a run from
        ``start`` [s] in steps of ``h`` [s] (each row's time start + (k + 1) h, as the master
        counts)."""
        self._writer = writer
        record = self._batch.record
        record.start, record.h, record.step = start, h, k
        self._point_at_block()

    def _point_at_block(self) -> None:
        times, targets, row, rows = self._writer.shared_block()
        record = self._batch.record
        for b, (block, bus) in enumerate(targets):
            record.blocks[b], record.buses[b] = block.ctypes.data, bus.ctypes.data
            record.row_bytes[b] = bus.nbytes
        record.n_blocks, record.row = len(targets), row
        record.sync_at = min(rows, (row // SYNC_ROWS + 1) * SYNC_ROWS)
        record.times = times.ctypes.data
        self._block = (times, targets)

    def _sync(self) -> None:
        if self._writer.filled(self._batch.record.row):
            self._point_at_block()
        else:
            record = self._batch.record
            record.sync_at = min(self._writer.block_rows, record.row + SYNC_ROWS)

    def unrecord(self, reached: float) -> None:
        """Take back the row of the step that reached ``reached`` [s], if this batch recorded
        it (a step that a later fault or another component's end request undid)."""
        record = self._batch.record
        if self._writer is not None and record.row and self._block[0][record.row - 1] == reached:
            record.row -= 1

    def stop_recording(self, hand_off: bool = True) -> None:
        """Give the writer the rows recorded (handed off when the block is full, unless not
        ``hand_off``: the writer is closing) and record no more."""
        if self._writer is not None:
            record = self._batch.record
            record.times = None
            self._writer.filled(record.row, hand_off)
            self._writer = self._block = None

    def _settle(self, status: int, time: float, after: float) -> SimulationTerminated | None:
        if status == SYNC:
            self._sync()
            return self.run(time, after)
        ended = None
        batch = self._batch
        while status:
            position = batch.position
            index, phase = ((position % self._n, position // self._n) if self._jacobi
                            else divmod(position, 3))
            component = self.components[index]
            batch.position = 0
            if phase == 0:
                raise component.set_failure(time, KINDS[batch.kind], status)
            if phase == 2:
                raise component.get_failure(after, KINDS[batch.kind], status)
            outcome = component.step_outcome(time, self._steps[index], status)
            ended = ended or outcome
            batch.position = position + 1
            status = self._step(self._pointer, time)
        return ended
