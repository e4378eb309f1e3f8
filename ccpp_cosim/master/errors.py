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
    """One or more connections do not fit the components' variables."""

    def __init__(self, problems: list[str]) -> None:
        self.problems = problems
        super().__init__("; ".join(problems))


class SimulationError(MasterError):
    """A run stopped by a fault: names the component, the variable (if one) and the time."""

    def __init__(self, component: str, time: float, message: str,
                 variable: str | None = None) -> None:
        self.component, self.time, self.variable, self.message = component, time, variable, message
        target = f"{component}.{variable}" if variable else component
        super().__init__(f"{target} at t = {time:.9g} s: {message}")


class SimulationInterrupted(SimulationError):
    """The user pressed Ctrl-C; the results up to the last finished step are on disk."""
