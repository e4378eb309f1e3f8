"""The console's run: the master's own run loop in a stepping thread, paced, steered, recorded.

:class:`ConsoleSession` runs :meth:`ccpp_cosim.master.Simulation.run` — the same results CSV and
``run.json`` as ``ccpp-cosim run`` — in a thread of its own, with :class:`ConsolePacer` as the
run's pacer. After each communication step the pacer waits for the step's wall-clock deadline
(real time × ``speed``; paused: until resumed or single-stepped), then takes every queued action
and applies what it changes to the controller's inputs (bus slots) and tunable parameters, at the
start of the next step, as the master applies a system file's events; each value set is
recorded as an event at that step's time. After the step the session copies the panel's signals
into a ring buffer. Nothing a page does takes a lock the stepping thread waits on for longer than
a queue append or a ring-row copy.

The run ends on *stop* (or :meth:`ConsoleSession.stop`), on a fault, or on an emergency stop
with the rig in the loop (the rig is commanded SAFE at once: the proxy's close, as at every end
of a run). Then ``run.json`` gets the operator's actions (``console``: wall time, simulation
time, step, client, action, values, and what was refused) and the run folder a
``replay.toml`` (:mod:`ccpp_cosim.console.replay`).
"""

from __future__ import annotations

import json
import math
import os
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ccpp_cosim.console.access import ControlSeat
from ccpp_cosim.console.commands import CONTROL_ACTIONS, Action, CommandQueue
from ccpp_cosim.console.replay import write_replay
from ccpp_cosim.console.ring import RingBuffer
from ccpp_cosim.console.state import CONTROLLER_INPUTS, GAIN_PARAMETERS, OperatorState
from ccpp_cosim.hw.pacing import WallClockPacer
from ccpp_cosim.master.errors import SimulationInterrupted
from ccpp_cosim.master.spec import Event, SystemSpec

CONTROLLER = "controller"
#: The panel's signals, where the system has them (a rig in the loop has no plant internals).
PANEL_SIGNALS = (
    "controller.speed_reference_rpm", "controller.hall_speed_rpm", "bldc.speed_rpm",
    "controller.v_ref", "controller.enable", "bldc.i_dc", "bldc.i_a",
    *(f"controller.L_target_{j}" for j in (1, 2, 3)),
    *(f"controller.L_measured_{j}" for j in (1, 2, 3)),
    *(f"controller.pulse_rate_{j}" for j in (1, 2, 3)),
    *(f"linkage.pulses_{j}" for j in (1, 2, 3)),
    "linkage.collective", "linkage.cyclic1", "linkage.cyclic2",
    *(f"linkage.blade_pitch_{j}" for j in (1, 2, 3, 4)),
    "propeller.thrust_mean", "propeller.torque_mean", "propeller.torque",
    "propeller.force_y_mean", "propeller.force_z_mean",
    "controller.force_y_cmd", "controller.force_z_cmd", "controller.thrust_cmd",
    "rig.rig_state", "rig.fault_flags", "rig.round_trip", "rig.link_failed_steps",
    "rig.link_crc_errors", "rig.link_timeouts", "rig.link_ok",
)
LIVE_SECONDS = 12.0   # s of simulation kept for the plots
CONSOLE_STOP_TIME = 1e7   # s: the run's stop time (the operator stops it)
#: s: a simulation this far behind its wall-clock schedule starts a new one from where it is
#: (the late step counted), so that it slows down rather than racing to catch up; a rig run
#: keeps its schedule (hw.pacing).
REANCHOR_LATENESS = 0.25
SWITCH_INTERVAL = 2e-4    # s, the interpreter's thread switch interval while a console runs
#: Niceness the stepping thread asks for when paced at real time or slower (Linux; allowed to
#: root, with CAP_SYS_NICE, or by a nice limit, e.g. ``@operator - nice -10`` in
#: /etc/security/limits.conf): a browser on the same machine then waits for the stepping
#: thread, not the other way round. None: as started.
STEPPING_NICE: int | None = -10


class _SwitchInterval:
    """The interpreter's switch interval at :data:`SWITCH_INTERVAL` while any console steps,
    the one before it restored when the last ends. The page's server shares the interpreter:
    at Python's default (5 ms) a stepping thread woken at its deadline could wait that long
    for the interpreter lock, longer than a 2 ms step."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._running = 0
        self._before = 0.0

    def enter(self) -> None:
        with self._lock:
            if not self._running:
                self._before = sys.getswitchinterval()
            self._running += 1
            sys.setswitchinterval(SWITCH_INTERVAL)

    def leave(self) -> None:
        with self._lock:
            self._running -= 1
            if not self._running:
                sys.setswitchinterval(self._before)


_SWITCH = _SwitchInterval()


def _stepping_priority(speed: float) -> str:
    """The calling thread at :data:`STEPPING_NICE` where the system allows it while paced at
    real time or slower (a faster simulation keeps a core busy: at a raised priority it would
    starve the page), else at the process's own; what it got."""
    if STEPPING_NICE is None or not sys.platform.startswith("linux"):
        return "as started"
    own = os.getpriority(os.PRIO_PROCESS, os.getpid())
    wanted = STEPPING_NICE if speed <= 1.0 else own
    try:  # on Linux a thread's id names that thread alone
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), wanted)
    except OSError as error:
        return f"nice {own} (nice {wanted} not allowed: {error.strerror})"
    return f"nice {wanted}"


def check_system(system: SystemSpec) -> None:
    """ValueError (one line) unless the system has the controller the console drives."""
    if CONTROLLER not in {c.name for c in system.components}:
        raise ValueError(f"system {system.name!r} has no component {CONTROLLER!r}: the "
                         "console drives the controller's inputs (docs/interface.md)")


def with_panel_outputs(system: SystemSpec) -> SystemSpec:
    """The system recording the panel's signals too (the master puts only recorded and
    connected outputs on its buses); those of components it does not have are left out."""
    if not system.outputs:
        return system
    names = {c.name for c in system.components}
    extra = [s for s in PANEL_SIGNALS
             if s.split(".", 1)[0] in names and s not in system.outputs]
    return system.with_changes(outputs=tuple(system.outputs) + tuple(extra))


@dataclass
class Segment:
    """One stretch of constant pacing (between pauses and speed changes)."""

    pacer: WallClockPacer
    speed: float


@dataclass(frozen=True)
class ConsolePacingReport:
    """Pacing over the whole run: every segment's steps added up."""

    steps: int
    late_steps: int
    worst_lateness: float   # s
    tolerance: float        # s
    segments: int

    @property
    def late_fraction(self) -> float:
        return self.late_steps / self.steps if self.steps else 0.0

    def as_dict(self) -> dict[str, Any]:
        return {**asdict(self), "late_fraction": self.late_fraction}

    def summary(self) -> str:
        return (f"{self.steps} steps, {self.late_steps} late by more than "
                f"{1e3 * self.tolerance:.2f} ms ({100 * self.late_fraction:.2f} %), worst "
                f"lateness {1e3 * self.worst_lateness:.3f} ms")


@dataclass
class LogEntry:
    """One operator action as recorded: wall time [s since the epoch], simulation time [s],
    base step, client, action, values, and the refusal or the controller values it set."""

    wall: float
    time: float
    step: int
    client: str
    action: str
    values: dict[str, Any]
    refused: str | None = None
    applied: dict[str, Any] = field(default_factory=dict)


class ConsolePacer:
    """The run's pacer: wall-clock pacing, pause and single step, and the point at which the
    session applies the queued actions (between two steps). The first step is not paced (it
    loads compiled kernels); a simulation more than :data:`REANCHOR_LATENESS` late is paced
    anew from there."""

    def __init__(self, session: ConsoleSession, speed: float, paused: bool) -> None:
        self._session = session
        self.speed = speed
        self.paused = paused
        self.single_steps = 0
        self._warm = False
        self._segments: list[Segment] = []   # the current one
        self._done = (0, 0, 0.0)   # finished segments: steps, late steps, worst lateness [s]
        self._count = 0
        self._t = 0.0

    def _new_segment(self, t: float) -> None:
        if self._segments:  # a finished segment is kept as its totals only
            done = self._segments.pop().pacer.report()
            self._done = (self._done[0] + done.steps, self._done[1] + done.late_steps,
                          max(self._done[2], done.worst_lateness))
        self._session.stepping_priority = _stepping_priority(self.speed)
        pacer = WallClockPacer(t_start=t, speed=self.speed)
        pacer.start()
        self._segments.append(Segment(pacer, self.speed))
        self._count += 1

    def start(self) -> None:
        self._new_segment(self._session.system.start_time)

    def wait(self, t: float) -> float:
        self._t = t
        lateness = 0.0 if self.paused else self._segments[-1].pacer.wait(t)
        session = self._session
        if not self._warm:  # the first step loads the models' compiled kernels: not paced
            self._warm = True
            self._segments.clear()
            self._count = 0
            self._new_segment(t)
        elif lateness > REANCHOR_LATENESS and not session.hil:
            self._new_segment(t)  # a simulation that fell behind slows down, not races
        while True:
            was = (self.paused, self.speed)
            session.apply_queued(t)
            if (self.paused, self.speed) != was and not self.paused:
                self._new_segment(t)
            if not self.paused:
                return lateness
            if self.single_steps:
                self.single_steps -= 1
                return lateness
            session.queue.wait(0.05)

    def report(self) -> ConsolePacingReport:
        steps, late, worst = self._done
        tolerance = 0.0
        if self._segments:
            current = self._segments[-1].pacer.report()
            steps, late = steps + current.steps, late + current.late_steps
            worst, tolerance = max(worst, current.worst_lateness), current.tolerance
        return ConsolePacingReport(steps, late, worst, tolerance, self._count)


class ConsoleSession:
    """A system run live for the console: build with the system and the mode, :meth:`start`,
    put actions into :attr:`queue` (through :meth:`submit`), :meth:`stop`, :meth:`join`."""

    def __init__(self, system: SystemSpec, out_dir: Path, *, replay_system: SystemSpec,
                 mode: str = "fmu", fmu_dir: Path | None = None, hil: bool = False,
                 speed: float = 1.0, paused: bool = False,
                 seat: ControlSeat | None = None) -> None:
        from ccpp_cosim.master import Simulation

        if hil and (speed != 1.0 or paused):
            raise ValueError("--speed and --paused: with the rig in the loop the run is paced "
                             "to real time (the rig's watchdog does not pause)")
        self.hil = hil
        self.out_dir = Path(out_dir)
        self.seat = seat or ControlSeat()
        self.queue = CommandQueue()
        self.log: list[LogEntry] = []
        self.events: list[Event] = []
        self.messages: list[str] = []
        self.error: BaseException | None = None
        self.result: Any = None
        self.replay_path: Path | None = None
        self._stop_requested: str | None = None
        self._estop_pending = False
        check_system(system)
        self._replay_system = replay_system
        self.state = OperatorState(gains={})
        self._applied = self.state.controller_inputs()
        initial = tuple(Event(system.start_time, (CONTROLLER, name), value)
                        for name, value in self._applied.items())
        self.events.extend(initial)
        system = system.with_changes(events=initial, stop_time=CONSOLE_STOP_TIME)
        self.simulation = Simulation(system, mode=mode, fmu_dir=fmu_dir)
        self.system = system
        controller = self.simulation.components[CONTROLLER]
        missing = [name for name in CONTROLLER_INPUTS if name not in controller.variables]
        if missing:
            self.simulation.close()
            raise ValueError(f"component {CONTROLLER!r} lacks the controller inputs "
                             f"{', '.join(missing)} (is it the CCPP controller?)")
        parameters = system.component(CONTROLLER).parameters
        for parameter in GAIN_PARAMETERS.values():
            start = controller.variables[parameter].start
            self.state.gains[parameter] = float(parameters.get(
                parameter, start if start is not None else 0.0))
        self._applied.update(self.state.gains)
        self.signals = [s for s in PANEL_SIGNALS
                        if tuple(s.split(".", 1)) in self.simulation.slot]
        self._columns = [self.simulation.slot[tuple(s.split(".", 1))] for s in self.signals]
        self._by_kind = {}
        for position, (kind, index) in enumerate(self._columns):
            self._by_kind.setdefault(kind, ([], []))
            self._by_kind[kind][0].append(position)
            self._by_kind[kind][1].append(index)
        self._row = np.zeros(len(self.signals))
        capacity = max(64, int(math.ceil(LIVE_SECONDS / system.step)))
        self.ring = RingBuffer(self.signals, capacity)
        self.pacer = ConsolePacer(self, speed, paused)
        self.step_applied: dict[int, float] = {}   # step → wall time its actions were applied
        self._thread: threading.Thread | None = None
        self.stepping_priority = "not started"
        self.t = system.start_time
        self.step_index = 0

    # ------------------------------------------------------------------ the page's side

    def submit(self, action: Action) -> str | None:
        """Queue an action; a one-line reason if the client may not command."""
        if not self.seat.holds(action.client):
            return f"{action.name} refused: this client watches read-only (another controls)"
        self.queue.put(action)
        return None

    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    # ------------------------------------------------------------------ the stepping thread

    def start(self) -> None:
        _SWITCH.enter()
        self._thread = threading.Thread(target=self._run, name="console-stepping", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            self.result = self.simulation.run(self.out_dir, progress=False, pacer=self.pacer,
                                              on_step=self._sample)
        except SimulationInterrupted:
            pass
        except BaseException as error:  # noqa: BLE001 - shown on the page and by the command
            self.error = error
        finally:
            try:
                self._finish()
            finally:
                _SWITCH.leave()

    def _sample(self, t: float) -> None:
        buses = self.simulation.buses
        row = self._row
        for kind, (positions, indices) in self._by_kind.items():
            row[positions] = buses[kind][indices]
        self.ring.append(t, time.time(), row)

    def _step_of(self, t: float) -> int:
        return round((t - self.system.start_time) / self.system.step)

    def apply_queued(self, t: float) -> None:
        """Between steps: take the queued actions and set what they change, at time ``t``."""
        self.t = t
        step = self._step_of(t)
        self.step_index = step
        changed = self.state.end_jogs(step)
        actions = self.queue.take_all()
        if self._watch_seat():
            actions.append(Action("estop", {}, "console (controlling client silent)"))
        for action in actions:
            entry = LogEntry(time.time(), t, step, action.client, action.name,
                             dict(action.values))
            self.log.append(entry)
            if action.name in CONTROL_ACTIONS:
                entry.refused = self.state.apply(action, step, self.system.step)
                changed = changed or entry.refused is None
                if action.name == "estop" and self.hil:
                    self._stop_requested = "emergency stop: rig commanded SAFE"
            else:
                self._steer(action)
            if entry.refused:
                self.messages.append(entry.refused)
        if changed:
            applied = self._set_inputs(t)
            if actions:
                actions_entry = self.log[-1]
                actions_entry.applied = applied
            self.step_applied[step] = time.time()
        if self._stop_requested:
            raise SimulationInterrupted(t)

    def _watch_seat(self) -> bool:
        """With the rig in the loop, True when the armed console lost its controlling client."""
        if not (self.hil and self.state.armed):
            return False
        silent = self.seat.silent_for()
        return silent is None or silent > self.seat.silence

    def _steer(self, action: Action) -> None:
        pacer = self.pacer
        if action.name == "pause" and not self.hil:
            pacer.paused = True
        elif action.name == "resume":
            pacer.paused = False
        elif action.name == "single_step" and not self.hil:
            pacer.paused = True
            pacer.single_steps += 1
        elif action.name == "speed" and not self.hil:
            pacer.speed = action.values["factor"]
        elif action.name == "stop":
            self._stop_requested = action.values.get("reason", "stopped from the console")
        elif self.hil:
            self.log[-1].refused = f"{action.name} refused: the rig runs in real time"

    def _set_inputs(self, t: float) -> dict[str, Any]:
        """Set the controller inputs and gains that changed; each recorded as an event."""
        simulation = self.simulation
        controller = simulation.components[CONTROLLER]
        applied: dict[str, Any] = {}
        for name, value in self.state.controller_inputs().items():
            if self._applied.get(name) != value:
                simulation.set_input(CONTROLLER, name, value)
                applied[name] = value
        for name, value in self.state.gains.items():
            if self._applied.get(name) != value:
                controller.set_values({name: value})
                applied[name] = value
        self._applied.update(applied)
        self.events.extend(Event(t, (CONTROLLER, name), value) for name, value in applied.items())
        return applied

    # ------------------------------------------------------------------ ending

    def stop(self, reason: str = "stopped from the console") -> None:
        self.queue.put(Action("stop", {"reason": reason}, "console"))

    def join(self, timeout: float | None = None) -> bool:
        if self._thread is not None:
            self._thread.join(timeout)
        return not self.running()

    def _finish(self) -> None:
        end = self.t
        try:
            self.replay_path = write_replay(
                self.out_dir / "replay.toml",
                self._replay_system, list(self.events), end,
                comment=f"Replay of the console run in {self.out_dir}: every operator action "
                        "as an event.\nccpp-cosim run replay.toml gives the same results "
                        "(simulation).")
            self._record(end)
        except OSError as error:
            self.messages.append(f"{self.out_dir}: could not write the record: {error}")

    def _record(self, end: float) -> None:
        path = self.out_dir / "run.json"
        record = json.loads(path.read_text(encoding="utf-8")) if path.is_file() else {}
        if record.get("status") == "interrupted" and self._stop_requested:
            record["message"] = f"{self._stop_requested} at t = {end:.9g} s"
        record["console"] = {
            "hil": self.hil, "replay": "replay.toml", "end_time_s": end,
            "stepping_priority": self.stepping_priority,
            "actions": [asdict(entry) for entry in self.log],
            "events": len(self.events),
        }
        path.write_text(json.dumps(record, indent=2, default=str) + "\n", encoding="utf-8")

    # ------------------------------------------------------------------ what a page shows

    def status(self) -> dict[str, Any]:
        state = self.state
        return {
            "t": self.t, "armed": state.armed, "estopped": state.estopped,
            "paused": self.pacer.paused, "speed": self.pacer.speed, "hil": self.hil,
            "running": self.running(), "pacing": self.pacer.report(),
            "error": None if self.error is None else str(self.error),
        }

