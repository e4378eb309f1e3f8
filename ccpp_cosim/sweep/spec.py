"""Sweep files: which system to run, which parameters to vary and how, which figures to extract.

A sweep is a TOML file (``docs/sweeps.md`` documents every key with examples)::

    [sweep]
    name = "lag-gain"
    system = "lag-chain"          # built-in name, or a path relative to this file
    mode = "in-process"           # or "fmu"
    method = "grid"               # "grid", "random" or "lhs" (how [parameters] with a
    samples = 20                  #  distribution are drawn); samples and seed for the last two
    seed = 1

    [parameters]
    "lag3.K" = { values = [1.0, 2.0, 4.0] }                 # a list
    "lag1.T" = { start = 0.05, stop = 0.2, num = 4 }        # a grid (linspace; log = true)
    "lag2.T" = { distribution = "uniform", low = 0.02, high = 0.1 }   # sampled

    [figures]
    y_final = { signal = "lag3.y", kind = "final" }

A swept name is ``component.parameter`` (a parameter, or the start value of an input),
``component.variable@time`` (the value of the system's event that sets it at that time) or
``system.step`` / ``system.stop_time``. Listed and gridded parameters are the axes of a full
factorial; sampled parameters draw ``samples`` points (random or Latin hypercube, from ``seed``),
and every grid point runs every sample. ``[[cases]]`` adds explicit combinations as one more
axis. :func:`load_sweep` turns a file
into a :class:`SweepSpec`; every mistake raises :class:`SweepFileError` naming file and item.
"""

from __future__ import annotations

import hashlib
import importlib.util
import itertools
import json
import math
import tomllib
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ccpp_cosim.build import PACKAGE_DIR
from ccpp_cosim.master.errors import SystemFileError
from ccpp_cosim.master.spec import (Scalar, SystemSpec, apply_values, event_index, known_table,
                                    load_system)
from ccpp_cosim.sweep.figures import FIGURE_KINDS, Figure, parse_figure

Method = Literal["grid", "random", "lhs"]
METHODS = ("grid", "random", "lhs")
DISTRIBUTIONS = ("uniform", "loguniform", "normal", "lognormal")
#: Settings of the system itself that a sweep may vary, as ``system.<key>``.
SYSTEM_KEYS = ("step", "stop_time")


class SweepFileError(SystemFileError):
    """A sweep description that cannot be used: names the file and the item."""


@dataclass(frozen=True)
class Axis:
    """A swept parameter with its values listed (``values``) or laid out (``start/stop/num``)."""

    name: str
    values: tuple[Scalar, ...]


@dataclass(frozen=True)
class Sampled:
    """A parameter drawn from a distribution: uniform/loguniform on [low, high],
    normal/lognormal with ``mean`` and ``std`` (of the logarithm for lognormal)."""

    name: str
    distribution: str
    a: float  # low, or mean
    b: float  # high, or std

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        """Map uniform samples on (0, 1) to this distribution (inverse CDF)."""
        if self.distribution == "uniform":
            return self.a + (self.b - self.a) * u
        if self.distribution == "loguniform":
            return np.exp(math.log(self.a) + (math.log(self.b) - math.log(self.a)) * u)
        from scipy.special import ndtri  # the standard normal's inverse CDF

        normal = ndtri(np.clip(u, 1e-12, 1 - 1e-12))
        value = self.a + self.b * normal
        return np.exp(value) if self.distribution == "lognormal" else value


@dataclass(frozen=True)
class Case:
    """One run of a sweep: its stable id, its position in the sweep and the values it sets."""

    run_id: str
    index: int
    values: dict[str, Scalar]


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: the system to run, what to vary and how, and the figures to extract."""

    name: str
    system: SystemSpec
    mode: str = "in-process"
    method: Method = "grid"
    samples: int = 0
    seed: int | None = None
    axes: tuple[Axis, ...] = ()
    sampled: tuple[Sampled, ...] = ()
    cases: tuple[dict[str, Scalar], ...] = ()
    figures: tuple[Figure, ...] = ()
    description: str = ""
    path: Path | None = None
    #: The file's [plots] table: ``lines_by`` (an axis: lines of each figure against the other
    #: axis, one per value of it), ``reference`` ({table = "module:function", figure, label}:
    #: published points drawn with them; the function returns (x, by, value) arrays), ``xy``
    #: (two figures: the second against the first, one line per value of ``lines_by``).
    plots: dict[str, Any] = field(default_factory=dict)

    @property
    def parameters(self) -> list[str]:
        """Every varied name, in the order of the table's columns."""
        names = [axis.name for axis in self.axes] + [s.name for s in self.sampled]
        for case in self.cases:
            names += [name for name in case if name not in names]
        return names

    def fingerprint(self) -> str:
        """What every run shares: the system as run, the mode and the code that runs it (not
        the system file's location, description or plots, which change no result)."""
        system = asdict(self.system)
        for key in ("path", "description", "plots"):
            system.pop(key, None)
        text = json.dumps({"system": system, "mode": self.mode,
                           "code": code_fingerprint(self.system)}, sort_keys=True, default=repr)
        return hashlib.sha256(text.encode()).hexdigest()

    def draw_samples(self) -> list[dict[str, float]]:
        """The sampled parameters' points: the same ``seed`` gives the same points."""
        if not self.sampled:
            return [{}]
        d = len(self.sampled)
        if self.method == "lhs":
            from scipy.stats import qmc  # imported here: slow to import, needed only here

            try:
                sampler = qmc.LatinHypercube(d=d, rng=np.random.default_rng(self.seed))
            except TypeError:  # scipy < 1.15
                sampler = qmc.LatinHypercube(d=d, seed=np.random.default_rng(self.seed))
            unit = sampler.random(self.samples)
        else:
            unit = np.random.default_rng(self.seed).random((self.samples, d))
        columns = [p.from_unit(unit[:, k]) for k, p in enumerate(self.sampled)]
        return [{p.name: float(columns[k][i]) for k, p in enumerate(self.sampled)}
                for i in range(self.samples)]

    def runs(self) -> list[Case]:
        """Every run: the product of the axes, the explicit cases and the samples."""
        grid_axes = [[{axis.name: value} for value in axis.values] for axis in self.axes]
        if self.cases:
            grid_axes.append([dict(case) for case in self.cases])
        points = []
        for combo in itertools.product(*grid_axes, self.draw_samples()):
            values: dict[str, Scalar] = {}
            for part in combo:
                values.update(part)
            points.append(values)
        fingerprint = self.fingerprint()
        return [Case(run_id(fingerprint, values), k, values) for k, values in enumerate(points)]


def _module_file(module: str) -> Path | None:
    try:
        found = importlib.util.find_spec(module)
    except (ImportError, ValueError):
        return None
    return Path(found.origin) if found is not None and found.origin else None


def code_fingerprint(system: SystemSpec) -> str:
    """A hash of the code behind the runs: every source file of ccpp_cosim (the master, the
    models, the FMU slave), each component's FMU file or wrapper script, and the module of each
    model from outside the package. Changed code gives new run ids, so a resumed sweep never
    mixes rows from old and new models."""
    files = sorted(PACKAGE_DIR.rglob("*.py"))
    for component in system.components:
        if component.fmu is not None and component.fmu.endswith((".fmu", ".py")):
            files.append(Path(component.fmu))
        if component.model is not None:
            origin = _module_file(component.model.partition(":")[0])
            if origin is not None and PACKAGE_DIR not in origin.parents:
                files.append(origin)
    digest = hashlib.sha256()
    for path in files:
        inside = PACKAGE_DIR in path.parents
        digest.update(str(path.relative_to(PACKAGE_DIR) if inside else path.name).encode())
        try:
            digest.update(path.read_bytes())
        except OSError:
            digest.update(b"missing")
    return digest.hexdigest()


def run_id(fingerprint: str, values: dict[str, Scalar]) -> str:
    """A run's stable id: the same system, mode and parameter values give the same id."""
    text = json.dumps({"system": fingerprint,
                       "values": {k: [type(v).__name__, repr(v)] for k, v in values.items()}},
                      sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# --- parsing ---------------------------------------------------------------------------------

def _number(value: Any, path: Path | None, item: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SweepFileError(path, item, f"{value!r} is not a finite number")
    return float(value)


def _check_target(name: str, system: SystemSpec, path: Path | None, item: str) -> None:
    if "@" in name:
        signal, _, at = name.partition("@")
        try:
            float(at)
        except ValueError:
            raise SweepFileError(path, item, f"{name!r}: {at!r} is not a time in s") from None
        _check_target(signal, system, path, item)
        if event_index(system, name) is None:
            times = [f"{e.time:g}" for e in system.events if ".".join(e.target) == signal]
            known = f"events of {signal} at {', '.join(times)} s" if times else \
                f"no event sets {signal}"
            raise SweepFileError(path, item, f"no event at {at} s ({known})")
        return
    owner, dot, variable = name.partition(".")
    if not dot or not owner or not variable or "." in variable:
        raise SweepFileError(path, item, f"{name!r} is not of the form 'component.parameter'")
    names = {spec.name for spec in system.components}
    if owner == "system" and owner not in names:
        if variable not in SYSTEM_KEYS:
            raise SweepFileError(path, item, f"only system.{' and system.'.join(SYSTEM_KEYS)} "
                                 "can be swept")
        return
    if owner not in names:
        raise SweepFileError(path, item, f"no component {owner!r} in system {system.name!r} "
                             f"(components: {', '.join(sorted(names))})")


def _parameter(name: str, raw: Any, system: SystemSpec, path: Path | None
               ) -> Axis | Sampled:
    item = f"parameters.{name}"
    _check_target(name, system, path, item)
    if isinstance(raw, list):
        raw = {"values": raw}
    if not isinstance(raw, dict):
        raise SweepFileError(path, item, "must be a list of values or a table "
                             "(values / start, stop, num / distribution)")
    keys = set(raw)
    if "values" in raw:
        values = raw["values"]
        if keys != {"values"} or not isinstance(values, list) or not values:
            raise SweepFileError(path, item, "'values' must be a non-empty list, alone")
        for value in values:
            if not isinstance(value, (int, float, bool, str)):
                raise SweepFileError(path, item, f"{value!r} is not a scalar value")
        if len(set(map(repr, values))) != len(values):
            raise SweepFileError(path, item, "lists a value twice")
        return Axis(name, tuple(values))
    if "start" in raw or "stop" in raw:
        if not {"start", "stop", "num"} <= keys <= {"start", "stop", "num", "log"}:
            raise SweepFileError(path, item, "a grid needs start, stop and num (and maybe log)")
        start = _number(raw["start"], path, f"{item}.start")
        stop = _number(raw["stop"], path, f"{item}.stop")
        num = raw["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise SweepFileError(path, f"{item}.num", f"{num!r} must be a whole number ≥ 1")
        log = raw.get("log", False)
        if not isinstance(log, bool):
            raise SweepFileError(path, f"{item}.log", f"{log!r} must be true or false")
        if log:
            if start <= 0 or stop <= 0:
                raise SweepFileError(path, item, "a log grid needs start and stop > 0")
            grid = np.geomspace(start, stop, num)
        else:
            grid = np.linspace(start, stop, num)
        return Axis(name, tuple(float(v) for v in grid))
    if "distribution" in raw:
        distribution = raw["distribution"]
        if distribution not in DISTRIBUTIONS:
            raise SweepFileError(path, f"{item}.distribution",
                                 f"{distribution!r} is not one of {', '.join(DISTRIBUTIONS)}")
        if distribution in ("uniform", "loguniform"):
            if keys != {"distribution", "low", "high"}:
                raise SweepFileError(path, item, f"{distribution} needs exactly low and high")
            low = _number(raw["low"], path, f"{item}.low")
            high = _number(raw["high"], path, f"{item}.high")
            if not high > low:
                raise SweepFileError(path, f"{item}.high", f"{high!r} must exceed low = {low!r}")
            if distribution == "loguniform" and low <= 0:
                raise SweepFileError(path, f"{item}.low", f"{low!r} must be > 0 for loguniform")
            return Sampled(name, distribution, low, high)
        if keys != {"distribution", "mean", "std"}:
            raise SweepFileError(path, item, f"{distribution} needs exactly mean and std")
        std = _number(raw["std"], path, f"{item}.std")
        if not std > 0:
            raise SweepFileError(path, f"{item}.std", f"{std!r} must be > 0")
        return Sampled(name, distribution, _number(raw["mean"], path, f"{item}.mean"), std)
    raise SweepFileError(path, item, "needs 'values', a grid (start, stop, num) "
                         "or a 'distribution'")


_SWEEP_KEYS = {"name", "description", "system", "scenario", "mode", "method", "samples", "seed",
               "stop_time", "step"}
_TOP_KEYS = {"sweep", "parameters", "cases", "figures", "plots"}
_PLOT_KEYS = {"lines_by", "reference", "xy"}


def _system_path(reference: str, path: Path | None) -> Path:
    from ccpp_cosim import systems

    if path is not None:
        local = path.parent / reference
        if local.is_file():
            return local
    return systems.resolve(reference)


def parse_sweep(data: dict[str, Any], path: Path | None = None,
                system: SystemSpec | None = None) -> SweepSpec:
    """Validate a sweep description read into Python data; ``system`` replaces the named one."""
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise SweepFileError(path, sorted(unknown)[0],
                             f"unknown section (known: {', '.join(sorted(_TOP_KEYS))})")
    head = _known_table(data.get("sweep", {}), "sweep", _SWEEP_KEYS, path)
    if system is None:
        if ("system" in head) == ("scenario" in head):
            raise SweepFileError(path, "sweep.system", "give 'system' or 'scenario' (one of them)")
        key = "system" if "system" in head else "scenario"
        if not isinstance(head[key], str):
            raise SweepFileError(path, f"sweep.{key}", f"{head[key]!r} must be a name or a path")
        system = load_system(_system_path(head[key], path))
    overrides = {}
    for key in SYSTEM_KEYS:
        if key in head:
            overrides[key] = _number(head[key], path, f"sweep.{key}")
            if overrides[key] <= 0:
                raise SweepFileError(path, f"sweep.{key}", "must be positive")
    if "stop_time" in overrides and overrides["stop_time"] <= system.start_time:
        raise SweepFileError(path, "sweep.stop_time", "must be after the system's start time")
    system = system.with_changes(**overrides) if overrides else system

    mode = head.get("mode", "in-process")
    if mode not in ("fmu", "in-process"):
        raise SweepFileError(path, "sweep.mode", f"{mode!r} is neither 'fmu' nor 'in-process'")
    method = head.get("method", "grid")
    if method not in METHODS:
        raise SweepFileError(path, "sweep.method", f"{method!r} is not one of {', '.join(METHODS)}")
    seed = head.get("seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise SweepFileError(path, "sweep.seed", f"{seed!r} must be a whole number ≥ 0")

    raw_parameters = data.get("parameters", {})
    if not isinstance(raw_parameters, dict):
        raise SweepFileError(path, "parameters", "must be a table of \"component.parameter\" = …")
    parsed = [_parameter(name, raw, system, path) for name, raw in raw_parameters.items()]
    axes = tuple(p for p in parsed if isinstance(p, Axis))
    sampled = tuple(p for p in parsed if isinstance(p, Sampled))

    samples = head.get("samples", 0)
    if sampled:
        if method == "grid":
            raise SweepFileError(path, "sweep.method", "parameters with a distribution need "
                                 "method = \"random\" or \"lhs\"")
        if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
            raise SweepFileError(path, "sweep.samples", f"{samples!r} must be a whole number ≥ 1")
        if seed is None:
            raise SweepFileError(path, "sweep.seed", "random and lhs sweeps need a seed "
                                 "(so that a rerun draws the same samples)")
    elif method != "grid":
        raise SweepFileError(path, "sweep.method", f"method {method!r} needs parameters with a "
                             "distribution")

    raw_cases = data.get("cases", [])
    if not isinstance(raw_cases, list):
        raise SweepFileError(path, "cases", "must be a list of tables of \"component.parameter\"")
    swept = {p.name for p in parsed}
    cases = []
    for k, case in enumerate(raw_cases):
        item = f"cases[{k}]"
        if not isinstance(case, dict) or not case:
            raise SweepFileError(path, item, "must be a non-empty table of name = value")
        for name, value in case.items():
            _check_target(name, system, path, f"{item}.{name}")
            if name in swept:
                raise SweepFileError(path, f"{item}.{name}", "is also in [parameters]")
            if not isinstance(value, (int, float, bool, str)):
                raise SweepFileError(path, f"{item}.{name}", f"{value!r} is not a scalar value")
        cases.append(dict(case))
    if not parsed and not cases:
        raise SweepFileError(path, "parameters", "nothing to vary: give [parameters] or [[cases]]")

    raw_figures = data.get("figures", {})
    if not isinstance(raw_figures, dict) or not raw_figures:
        raise SweepFileError(path, "figures", "needs at least one figure "
                             f"(kinds: {', '.join(FIGURE_KINDS)})")
    figures = []
    for name, raw in raw_figures.items():
        item = f"figures.{name}"
        if not name.isidentifier():
            raise SweepFileError(path, item, "figure names must be identifiers")
        try:
            figures.append(parse_figure(name, raw))
        except ValueError as error:
            raise SweepFileError(path, item, str(error)) from None
    clash = set(f.name for f in figures) & (swept | {n for c in cases for n in c})
    if clash:
        raise SweepFileError(path, f"figures.{sorted(clash)[0]}", "is also a swept parameter")

    plots = _plots(data.get("plots", {}), axes, figures, path)
    return SweepSpec(
        name=str(head.get("name", path.stem if path else "sweep")), plots=plots,
        description=str(head.get("description", "")),
        system=system, mode=mode, method=method, samples=samples if sampled else 0, seed=seed,
        axes=axes, sampled=sampled, cases=tuple(cases), figures=tuple(figures), path=path)


def _known_table(raw: Any, item: str, known: set[str], path: Path | None) -> dict[str, Any]:
    """``raw`` if it is a table of known keys, else SweepFileError naming the first unknown."""
    return known_table(raw, item, known, path, SweepFileError)


def _plots(raw: Any, axes: tuple[Axis, ...], figures: list[Figure], path: Path | None
           ) -> dict[str, Any]:
    """The [plots] table, checked: ``lines_by`` one of two or more axes, ``reference`` a table
    naming a ``module:function`` and one of the figures."""
    _known_table(raw, "plots", _PLOT_KEYS, path)
    names = [a.name for a in axes if len(a.values) > 1]
    if "lines_by" in raw and (raw["lines_by"] not in names or len(names) < 2):
        raise SweepFileError(path, "plots.lines_by", f"{raw['lines_by']!r} must be one of two or "
                             f"more swept axes (axes: {', '.join(names) or 'none'})")
    xy = raw.get("xy")
    if xy is not None and not (isinstance(xy, list) and len(xy) == 2 and "lines_by" in raw
                               and set(xy) <= {f.name for f in figures}):
        raise SweepFileError(path, "plots.xy", f"{xy!r} must be two figure names [x, y] "
                             "(with plots.lines_by)")
    reference = raw.get("reference")
    if reference is not None:
        if "lines_by" not in raw:
            raise SweepFileError(path, "plots.reference", "needs plots.lines_by")
        if not (isinstance(reference, dict) and isinstance(reference.get("table"), str)
                and reference["table"].count(":") == 1
                and reference.get("figure") in {f.name for f in figures}
                and set(reference) <= {"table", "figure", "label"}):
            raise SweepFileError(path, "plots.reference", f"{reference!r} must be "
                                 "{table = \"module:function\", figure = NAME, label = TEXT}")
    return dict(raw)


def load_sweep(path: Path | str) -> SweepSpec:
    """Read and validate a sweep file (TOML)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise SweepFileError(path, "file", error.strerror or str(error)) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise SweepFileError(path, "syntax", str(error)) from None
    return parse_sweep(data, path.resolve())


__all__ = ["Axis", "Case", "Sampled", "SweepFileError", "SweepSpec", "apply_values", "load_sweep",
           "parse_sweep", "run_id"]
