"""Errors of the master, each rendered as one line that says exactly what is wrong."""

from __future__ import annotations

from pathlib import Path


class MasterError(RuntimeError):
    """Base of every error the master reports to the user (the CLI prints it as one line)."""


class SystemFileError(MasterError):
    """A system description that cannot be used: names the file and the item."""

    def __init__(self, path: Path | str | None, item: str, message: str) -> None:
        self.path, self.item, self.message = path, item, message
        where = f"{path}: " if path else ""
        super().__init__(f"{where}{item}: {message}")


class ConnectionCheckError(MasterError):
    """Everything found wrong before the first step, all at once: connections that do not fit
    the components' variables, values that do not fit their variable's type, range or
    enumeration, recorded and plotted signals the system lacks, a stop time the step cannot
    reach. One sentence per problem, each naming its file (or option), item and value."""

    def __init__(self, problems: list[str]) -> None:
        self.problems = problems
        head = f"{len(problems)} problems before the run: " if len(problems) > 1 else ""
        super().__init__(head + "; ".join(problems))


class ResultsError(MasterError):
    """Results or a run folder that cannot be written or read: names the path and the reason."""

    def __init__(self, path: Path | str, reason: str) -> None:
        self.path, self.reason = path, reason
        super().__init__(f"{path}: {reason}")

    @classmethod
    def from_os_error(cls, error: OSError, path: Path | str | None = None) -> "ResultsError":
        where = error.filename if error.filename is not None else path
        return cls(where if where is not None else "?", error.strerror or str(error))


class SimulationError(MasterError):
    """A run stopped by a fault: names the component, the variable (if one) and the time."""

    def __init__(self, component: str, time: float, message: str,
                 variable: str | None = None) -> None:
        self.component, self.time, self.variable, self.message = component, time, variable, message
        target = f"{component}.{variable}" if variable else component
        super().__init__(f"{target} at t = {time:.9g} s: {message}")


class SimulationInterrupted(SimulationError):
    """SIGINT (Ctrl-C) or SIGTERM, caught between steps; the results up to the last finished
    step are on disk and every component was closed (a rig made safe)."""

    def __init__(self, time: float, what: str = "run", detail: str = "") -> None:
        MasterError.__init__(self, f"{what} interrupted at t = {time:.9g} s{detail}")
        self.component, self.time, self.variable = "master", time, None
        self.message = str(self)


class SimulationTerminated(SimulationError):
    """An FMU asked to end the run (doStep returned Discard with fmi2Terminated true): not a
    fault. ``end_time`` is the FMU's last successful time (fmi2LastSuccessfulTime)."""

    def __init__(self, component: str, time: float, message: str, end_time: float) -> None:
        super().__init__(component, time, message)
        self.end_time = end_time
