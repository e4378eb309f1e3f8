"""The in-process master's fast path (Model.fast_interface / step_fast) against the models' step():
the same systems run both ways give byte-identical results and leave the same attributes."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from ccpp_cosim import systems
from ccpp_cosim.bldc import BldcMotor
from ccpp_cosim.master import Simulation, load_system
from ccpp_cosim.master.errors import SimulationError
from ccpp_cosim.model import ModelError


def _run(name: str, stop_time: float, out: Path, fast: bool) -> tuple[bytes, dict[str, dict]]:
    spec = load_system(systems.available()[name]).with_changes(stop_time=stop_time)
    simulation = Simulation(spec, mode="in-process")
    if not fast:  # a step replaced on the instance: the component steps through step()
        for component in simulation.components.values():
            component.model.step = component.model.step
    simulation.run(out, progress=False)
    models = {name: component.model for name, component in simulation.components.items()}
    for name, component in simulation.components.items():
        assert (component._fast is not None) == fast, name
    attributes = {name: {v.name: getattr(model, v.name) for v in model.variables}
                  for name, model in models.items()}
    (csv,) = out.glob("*.csv")
    return csv.read_bytes(), attributes


def _same(a: object, b: object) -> bool:
    return type(a) is type(b) and (a == b or (isinstance(a, float) and math.isnan(a)
                                              and math.isnan(b)))


@pytest.mark.parametrize("name, stop_time", [
    (systems.DEFAULT_SYSTEM, 0.4),   # spin-up, switching motor, auto pitch
    ("thrust-vector", 0.3),          # the allocation, manual linkage, blade pitch inputs
])
def test_fast_path_equals_step(tmp_path: Path, name: str, stop_time: float) -> None:
    slow_csv, slow_attributes = _run(name, stop_time, tmp_path / "slow", fast=False)
    fast_csv, fast_attributes = _run(name, stop_time, tmp_path / "fast", fast=True)
    assert fast_csv == slow_csv
    for component, values in slow_attributes.items():
        different = [k for k, v in values.items() if not _same(v, fast_attributes[component][k])]
        assert not different, (component, different)


def test_bad_input_named_as_by_step() -> None:
    """A direction the motor cannot take ends the fast step with step()'s message (the
    inputs published first), and the attribute holds the value as an Integer."""
    motor = BldcMotor()
    motor.initialize(0.0)
    fast = motor.fast_interface()
    fast.inputs[fast.input_names.index("direction")] = 2.0
    with pytest.raises(ModelError, match=r"^direction = 2 must be \+1 or -1$"):
        motor.step_fast(0.0, 1e-3)
    assert motor.direction == 2 and type(motor.direction) is int


def test_event_on_an_unbound_input_reaches_the_fast_step(tmp_path: Path) -> None:
    """An input no bus feeds (the motor's load torque here) set between steps is what the
    fast step uses: a NaN set on it fails the run naming it."""
    spec = load_system(systems.available()[systems.DEFAULT_SYSTEM]).with_changes(
        stop_time=0.1)
    simulation = Simulation(spec, mode="in-process")
    simulation.initialize()
    component = simulation.components["controller"]
    assert component._fast is not None
    component.set_values({"speed_knob_V": float("nan")})
    held = component._fast.inputs[component._fast.input_names.index("speed_knob_V")]
    assert math.isnan(held)
    with pytest.raises(SimulationError, match="speed_knob_V = nan is not finite"):
        component.do_step(0.0, spec.step)
