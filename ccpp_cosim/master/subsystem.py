"""Part of a system stepped on its own, in process: the plant that a rig emulator serves.

The members keep their parameters, start values and the connections among them; every input a
non-member drove becomes a boundary input, every output a non-member read a boundary output,
both named by the member's variable name (they are the rig interface's names, docs/interface.md).
The hardware-in-the-loop swap (:mod:`ccpp_cosim.master.hil`) uses the same split, so the rig
emulator runs exactly the plant the all-simulated system runs.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from ccpp_cosim.master.errors import SystemFileError
from ccpp_cosim.master.runner import Simulation
from ccpp_cosim.master.spec import Connection, SystemSpec

_ENDLESS = 1 << 62  # a subsystem has no stop time: no component step is cut short


def split(system: SystemSpec, members: Sequence[str]) -> tuple[list[Connection], list[Connection],
                                                                 list[Connection]]:
    """The connections inside the members, into them from outside, and out of them."""
    unknown = [name for name in members if name not in {c.name for c in system.components}]
    if unknown:
        raise SystemFileError(system.path, "hil.replaces", f"no component {unknown[0]!r}")
    inside, inward, outward = [], [], []
    for connection in system.connections:
        source_in = connection.source[0] in members
        target_in = connection.target[0] in members
        if source_in and target_in:
            inside.append(connection)
        elif target_in:
            inward.append(connection)
        elif source_in:
            outward.append(connection)
    return inside, inward, outward


def _by_name(ends: list[tuple[str, str]], system: SystemSpec, what: str) -> dict[str, tuple[str, str]]:
    named: dict[str, tuple[str, str]] = {}
    for end in ends:
        if end[1] in named and named[end[1]] != end:
            raise SystemFileError(system.path, "hil", f"two {what} are both named {end[1]!r}: "
                                  f"{'.'.join(named[end[1]])} and {'.'.join(end)}")
        named[end[1]] = end
    return named


class Subsystem:
    """The members of ``system`` as one plant: ``reset()``, then ``advance(inputs, dt)``."""

    def __init__(self, system: SystemSpec, members: Sequence[str]) -> None:
        inside, inward, outward = split(system, members)
        self.inputs = _by_name([c.target for c in inward], system, "boundary inputs")
        self.outputs = _by_name([c.source for c in outward], system, "boundary outputs")
        self.spec = system.with_changes(
            name=f"{system.name}-plant",
            components=tuple(c for c in system.components if c.name in members),
            connections=tuple(inside), events=(), outputs=(), plots=(), hil=None)
        self._simulation: Simulation | None = None
        self._k = 0

    @property
    def step(self) -> float:
        return self.spec.step

    def reset(self) -> dict[str, float]:
        """Initialise (again) and return the boundary outputs."""
        self.close()
        self._simulation = Simulation(self.spec, mode="in-process",
                                      external_inputs=frozenset(self.inputs.values()))
        self._simulation.initialize()
        self._k = 0
        return self.read()

    def read(self) -> dict[str, float]:
        assert self._simulation is not None, "reset() first"
        return {name: self._simulation.value(*end) for name, end in self.outputs.items()}

    def advance(self, inputs: Mapping[str, float], dt: float) -> dict[str, float]:
        """Hold ``inputs`` (boundary names) for ``dt`` [s], a whole number of base steps."""
        assert self._simulation is not None, "reset() first"
        for name, value in inputs.items():
            self._simulation.set_input(*self.inputs[name], value)
        steps = max(1, round(dt / self.spec.step))
        for _ in range(steps):
            self._simulation.advance(self._k, _ENDLESS)
            self._k += 1
        return self.read()

    def close(self) -> None:
        if self._simulation is not None:
            self._simulation.close()
            self._simulation = None
