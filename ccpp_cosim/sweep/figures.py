"""Figures of merit: one number from one signal of a run (final value, RMS error, settling time…).

Every figure looks at the samples of ``signal`` in the window [``from``, ``to``] (s; the whole run
by default). Means, RMS values and integrals are time-weighted (trapezoidal rule), so they do not
depend on the output decimation. Step-response figures take the value at the window's start as
the initial value and ``target`` (default: the final value) as the value the signal steps to;
times are counted from the window's start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: kind → needs a reference
FIGURE_KINDS = {
    "final": False, "initial": False, "max": False, "min": False, "mean": False, "rms": False,
    "std": False, "peak_to_peak": False, "integral": False, "time_of_max": False,
    "time_of_min": False,
    "rms_error": True, "max_error": True, "iae": True, "ise": True,
    "settling_time": False, "rise_time": False, "overshoot": False,
}
_STEP_KINDS = ("settling_time", "rise_time", "overshoot")


@dataclass(frozen=True)
class Figure:
    """A figure of merit of one signal.

    ``reference``: a constant or a signal (``component.variable``) for the error kinds.
    ``target``: the value a step response goes to (default: the final value).
    ``tolerance``: settling band as a fraction of the step |target − initial| (default 0.02).
    ``t_from``/``t_to``: the window [s]. ``rise``: the fractions of the step that rise time spans.
    """

    name: str
    kind: str
    signal: str
    reference: float | str | None = None
    target: float | None = None
    tolerance: float = 0.02
    t_from: float | None = None
    t_to: float | None = None
    rise: tuple[float, float] = (0.1, 0.9)

    @property
    def signals(self) -> list[str]:
        """The signals this figure reads."""
        return [self.signal] + ([self.reference] if isinstance(self.reference, str) else [])


_KEYS = {"signal", "kind", "reference", "target", "tolerance", "from", "to", "rise"}


def _finite(value: object, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{key} = {value!r} is not a finite number")
    return float(value)


def parse_figure(name: str, raw: object) -> Figure:
    """A figure from its table in a sweep file; ValueError says what is wrong."""
    if not isinstance(raw, dict):
        raise ValueError("must be a table with 'signal' and 'kind'")
    unknown = set(raw) - _KEYS
    if unknown:
        raise ValueError(f"unknown key {sorted(unknown)[0]!r} (known: {', '.join(sorted(_KEYS))})")
    kind, signal = raw.get("kind"), raw.get("signal")
    if kind not in FIGURE_KINDS:
        raise ValueError(f"kind {kind!r} is not one of {', '.join(FIGURE_KINDS)}")
    for text in [signal] + ([raw["reference"]] if isinstance(raw.get("reference"), str) else []):
        if not isinstance(text, str) or text.count(".") != 1 or not all(text.split(".")):
            raise ValueError(f"signal {text!r} is not of the form 'component.variable'")
    reference = raw.get("reference")
    if FIGURE_KINDS[kind]:
        if reference is None:
            raise ValueError(f"kind {kind!r} needs a 'reference' (a constant or a signal)")
        if not isinstance(reference, str):
            reference = _finite(reference, "reference")
    elif reference is not None:
        raise ValueError(f"kind {kind!r} takes no 'reference'")
    target = raw.get("target")
    if target is not None:
        if kind not in _STEP_KINDS:
            raise ValueError(f"'target' applies to {', '.join(_STEP_KINDS)} only")
        target = _finite(target, "target")
    tolerance = _finite(raw.get("tolerance", 0.02), "tolerance")
    if not 0 < tolerance < 1:
        raise ValueError(f"tolerance = {tolerance!r} must be between 0 and 1")
    t_from = _finite(raw["from"], "from") if "from" in raw else None
    t_to = _finite(raw["to"], "to") if "to" in raw else None
    if t_from is not None and t_to is not None and not t_to > t_from:
        raise ValueError(f"to = {t_to!r} must be after from = {t_from!r}")
    rise = raw.get("rise", [0.1, 0.9])
    if not (isinstance(rise, list) and len(rise) == 2
            and 0 <= _finite(rise[0], "rise[0]") < _finite(rise[1], "rise[1]") <= 1):
        raise ValueError(f"rise = {rise!r} must be two fractions [low, high] with low < high")
    return Figure(name, kind, signal, reference, target, tolerance, t_from, t_to,
                  (float(rise[0]), float(rise[1])))


def figure_unit(figure: Figure, signal_unit: str | None) -> str:
    """The unit of a figure's value, from its signal's unit (for labels)."""
    unit = signal_unit or "1"
    if figure.kind in ("settling_time", "rise_time", "time_of_max", "time_of_min"):
        return "s"
    if figure.kind == "overshoot":
        return "%"
    if figure.kind in ("integral", "iae"):
        return f"{unit}.s"
    if figure.kind == "ise":
        return f"({unit})2.s"
    return unit


def _crossing(t: np.ndarray, excess: np.ndarray, k: int) -> float:
    """Time between samples k and k+1 where ``excess`` passes zero (linear interpolation)."""
    a, b = excess[k], excess[k + 1]
    return float(t[k] + (t[k + 1] - t[k]) * a / (a - b)) if a != b else float(t[k + 1])


def _first_reach(t: np.ndarray, progress: np.ndarray, level: float) -> float:
    """First time ``progress`` (0 at the start, 1 at the target) reaches ``level``."""
    reached = np.flatnonzero(progress >= level)
    if reached.size == 0:
        return math.nan
    k = int(reached[0])
    return float(t[0]) if k == 0 else _crossing(t, progress - level, k - 1)


def evaluate(figure: Figure, columns: dict[str, np.ndarray]) -> float:
    """The figure's value from a run's columns (``time`` and signals); NaN where undefined
    (a step response that never settles or never rises)."""
    for signal in figure.signals:
        if signal not in columns:
            recorded = ", ".join(k for k in columns if k != "time")
            raise KeyError(f"figure {figure.name}: no signal {signal!r} in the results "
                           f"(recorded: {recorded})")
    time = columns["time"]
    mask = np.ones(time.shape, dtype=bool)
    if figure.t_from is not None:
        mask &= time >= figure.t_from - 1e-9
    if figure.t_to is not None:
        mask &= time <= figure.t_to + 1e-9
    if not mask.any():
        raise ValueError(f"figure {figure.name}: no samples in the window "
                         f"[{figure.t_from}, {figure.t_to}] s")
    t, y = time[mask], columns[figure.signal][mask]
    duration = float(t[-1] - t[0])
    kind = figure.kind

    def time_mean(values: np.ndarray) -> float:
        return float(np.trapezoid(values, t) / duration) if duration > 0 else float(values[0])

    if FIGURE_KINDS[kind]:
        ref = (columns[figure.reference][mask] if isinstance(figure.reference, str)
               else np.full_like(y, figure.reference))
        error = y - ref
        if kind == "rms_error":
            return math.sqrt(time_mean(error ** 2))
        if kind == "max_error":
            return float(np.max(np.abs(error)))
        if kind == "iae":
            return float(np.trapezoid(np.abs(error), t))
        return float(np.trapezoid(error ** 2, t))  # ise
    if kind == "final":
        return float(y[-1])
    if kind == "initial":
        return float(y[0])
    if kind == "max":
        return float(np.max(y))
    if kind == "min":
        return float(np.min(y))
    if kind == "mean":
        return time_mean(y)
    if kind == "rms":
        return math.sqrt(time_mean(y ** 2))
    if kind == "std":
        return math.sqrt(max(time_mean((y - time_mean(y)) ** 2), 0.0))
    if kind == "peak_to_peak":
        return float(np.max(y) - np.min(y))
    if kind == "integral":
        return float(np.trapezoid(y, t))
    if kind == "time_of_max":
        return float(t[int(np.argmax(y))] - t[0])
    if kind == "time_of_min":
        return float(t[int(np.argmin(y))] - t[0])

    initial = float(y[0])
    target = figure.target if figure.target is not None else float(y[-1])
    step = target - initial
    if step == 0:
        return 0.0 if kind != "rise_time" else math.nan
    if kind == "overshoot":  # percent of the step
        return max(0.0, float(np.max((y - target) / step))) * 100.0
    if kind == "rise_time":
        progress = (y - initial) / step
        low, high = figure.rise
        return _first_reach(t, progress, high) - _first_reach(t, progress, low)
    # settling_time: the last time the signal is outside the band, then inside for good
    excess = np.abs(y - target) - figure.tolerance * abs(step)
    outside = np.flatnonzero(excess > 0)
    if outside.size == 0:
        return 0.0
    k = int(outside[-1])
    if k == len(t) - 1:
        return math.nan
    return _crossing(t, excess, k) - float(t[0])
