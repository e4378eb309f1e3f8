"""Driving FMUs through the scripted native host (``tests/c_host/fmi2_script.c``) and reading
what it printed, case by case.

A script is a list of command lines; each case starts with ``case NAME``. The host prints one
line per call and one per logger message, flushed, so when a process dies the cases before the
one that killed it are still whole, and the dying case is named.
"""

from __future__ import annotations

import math
import resource
import signal
import subprocess
import urllib.parse
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import read_model_description

from ccpp_cosim.export import interop

HOST_SOURCE = Path(__file__).resolve().parents[1] / "c_host" / "fmi2_script.c"
BAD_REALS = ("nan", "inf", "-inf", "1e300", "-1")
BAD_INTEGERS = ("-1", "7", "2147483647", "-2147483648")


@dataclass
class Call:
    """One call the host made: its command, status (or ``ok``/``NULL`` for an instance), the
    values it read, and the log messages (status, category, text) the FMU sent during it."""

    command: str
    status: str
    values: list[str]
    logs: list[tuple[int, str, str]]


@dataclass
class Case:
    name: str
    calls: list[Call] = field(default_factory=list)


@dataclass
class Run:
    """A script's run: the cases as far as they got, the exit code and the raw output."""

    returncode: int
    cases: dict[str, Case]
    output: str
    timed_out: bool = False

    @property
    def crashed(self) -> bool:
        return self.returncode < 0 or self.returncode == 128 + signal.SIGSEGV or self.timed_out

    def describe(self) -> str:
        if self.timed_out:
            return "hung (timeout)"
        if self.returncode < 0:
            return f"killed by signal {signal.Signals(-self.returncode).name}"
        return f"exit {self.returncode}"


def parse(output: str) -> dict[str, Case]:
    cases: dict[str, Case] = {}
    current = Case("(before the first case)")
    pending: list[tuple[int, str, str]] = []
    for line in output.splitlines():
        if line.startswith("== "):
            current = cases.setdefault(line[3:], Case(line[3:]))
            pending = []
        elif line.startswith("LOG "):
            parts = line.split(" ", 4)
            if len(parts) == 5:
                pending.append((int(parts[2]), parts[3], parts[4]))
        elif " -> " in line:
            command, _, rest = line.partition(" -> ")
            words = rest.split()
            current.calls.append(Call(command, words[0] if words else "", words[1:], pending))
            pending = []
    return cases


MEMORY_LIMIT = 6 << 30  # bytes of address space per process: a model that asks for more
# (an absurd array size from a bad parameter) gets a MemoryError, not the machine's memory


def limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def run(host: Path, lines: list[str], timeout: float = 120.0,
        env: dict[str, str] | None = None) -> Run:
    script = "\n".join(lines) + "\ncase end\n"
    try:
        done = subprocess.run([str(host)], input=script, capture_output=True, text=True,
                              timeout=timeout, env=env or interop.clean_environment(),
                              preexec_fn=limit_memory)
    except subprocess.TimeoutExpired as expired:
        output = expired.stdout.decode() if isinstance(expired.stdout, bytes) else (expired.stdout or "")
        return Run(-1, parse(output), output, timed_out=True)
    return Run(done.returncode, parse(done.stdout), done.stdout + done.stderr)


@dataclass(frozen=True)
class Variable:
    name: str
    vr: int
    type: str
    causality: str
    variability: str


@dataclass(frozen=True)
class Unpacked:
    """An FMU unpacked for the host: folder, identifier, GUID, variables."""

    folder: Path
    identifier: str
    guid: str
    variables: tuple[Variable, ...]

    def of(self, causality: str, kind: str | None = None,
           variability: str | None = None) -> list[Variable]:
        return [v for v in self.variables if v.causality == causality
                and (kind is None or v.type == kind)
                and (variability is None or v.variability == variability)]

    def library_line(self, slot: int = 0) -> str:
        return f"lib {slot} {urllib.parse.quote(str(self.folder))} {self.identifier} {self.guid}"


def unpack(fmu: Path, folder: Path) -> Unpacked:
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    description = read_model_description(str(fmu))
    variables = tuple(Variable(v.name, v.valueReference, v.type, v.causality, v.variability)
                      for v in description.modelVariables)
    return Unpacked(folder, description.coSimulation.modelIdentifier, description.guid,
                    variables)


def initialised(slot: int, lib: int = 0, logging: int = 1, name: str = "robust") -> list[str]:
    """Lines that instantiate into ``slot`` and initialise with defaults."""
    return [f"inst {slot} {lib} {name} - - {logging}", f"setup {slot} 0", f"enter {slot}",
            f"exit {slot}"]


def refusals_without_message(case: Case, threshold: int = 2) -> list[Call]:
    """Calls that refused (status >= ``threshold``, or no instance) without a message of
    status Discard or worse; pass 3 for an instance with logging off, where only errors must
    be logged. A call on a pointer that was never an instance has no logger to tell."""
    silent = []
    for call in case.calls:
        if call.command.startswith("bogus"):
            continue
        refused = call.status == "NULL" or (call.status.isdigit()
                                            and int(call.status) >= threshold)
        if refused and not any(status >= 2 for status, _, _ in call.logs):
            silent.append(call)
    return silent


def finite(values: list[str]) -> bool:
    return all(math.isfinite(float(v)) for v in values)
