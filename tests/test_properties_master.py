"""The master's stepping for random acyclic wirings of small blocks (in-process components).

For any directed acyclic wiring of step sources, gains, first-order lags and two-input sums,
declared in any order (components and connections shuffled), the master gives the same
results as for the wiring declared in dependency order, and both equal the discrete-time scheme
stepped by hand here, from its definition rather than from the master's code:

- initialisation along the graph: sources at their value at t0, lags at y0, gains and sums from
  their upstream's initial outputs;
- Gauss–Seidel: over the step from t to t + h each block sees its upstream's output of the same
  step (the value at t + h, already computed);
- Jacobi: each block sees its upstream's output of the previous step (the value at t);
- the blocks over a step with their input u held: step source y = value(t + h), gain y = k·u,
  sum y = a·u1 + b·u2, lag y ← K·u + (y − K·u)·exp(−h/T) (its ODE solved exactly);
- a block at rate r steps every r base steps over r·h (the last step cut at the stop time), from
  the inputs on the buses when it starts, and its output reaches the buses when its step ends
  (held there in between); in Gauss–Seidel order a block sees an upstream's output that
  reached the buses earlier in the same base step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ccpp_cosim.master import Simulation, parse_system
from ccpp_cosim.model import Model, real

from property_settings import bounded


class WeightedSum(Model):
    """y = a·u1 + b·u2 (direct feedthrough; the two-input block of these wirings).

    Inputs: ``u1``, ``u2`` [1]. Outputs: ``y`` [1]. Parameters: ``a``, ``b`` [1]."""

    variables = (
        real("u1", "input", 0.0, "1", "first input"),
        real("u2", "input", 0.0, "1", "second input"),
        real("y", "output", 0.0, "1", "weighted sum"),
        real("a", "parameter", 1.0, "1", "weight of u1"),
        real("b", "parameter", 1.0, "1", "weight of u2"),
    )

    def initialize(self, start_time: float) -> None:
        self.y = self.a * self.u1 + self.b * self.u2

    def step(self, t: float, dt: float) -> None:
        self.y = self.a * self.u1 + self.b * self.u2


MODELS = {"source": "ccpp_cosim.blocks:StepSource", "gain": "ccpp_cosim.blocks:Gain",
          "lag": "ccpp_cosim.blocks:FirstOrderLag", "sum": f"{__name__}:WeightedSum"}
INPUTS = {"source": (), "gain": ("u",), "lag": ("u",), "sum": ("u1", "u2")}


@dataclass(frozen=True)
class Block:
    kind: str
    parameters: dict
    upstream: tuple[int, ...]  # indices of the blocks feeding the inputs, all lower than its own
    rate: int = 1               # steps every ``rate`` base steps


weight = st.floats(-2.0, 2.0)
level = st.floats(-1.0, 1.0)


@st.composite
def wirings(draw: st.DrawFn) -> tuple[list[Block], float, int]:
    """Blocks in dependency order (block 0 is a source), the step [s] and the number of steps."""
    step = draw(st.sampled_from([1e-3, 2e-3]))
    n_steps = draw(st.integers(3, 25))
    n_blocks = draw(st.integers(2, 8))
    blocks = []
    for index in range(n_blocks):
        kind = "source" if index == 0 else draw(st.sampled_from(["source", "gain", "lag", "sum"]))
        upstream = tuple(draw(st.integers(0, index - 1)) for _ in INPUTS[kind])
        if kind == "source":
            # steps half-way between communication points: no tie in the step time
            parameters = {"initial": draw(level), "final": draw(level),
                          "t_step": (draw(st.integers(0, n_steps)) + 0.5) * step}
        elif kind == "gain":
            parameters = {"k": draw(weight)}
        elif kind == "lag":
            parameters = {"K": draw(weight), "T": draw(st.floats(0.5, 50.0)) * step,
                          "y0": draw(level)}
        else:
            parameters = {"a": draw(weight), "b": draw(weight)}
        blocks.append(Block(kind, parameters, upstream, draw(st.sampled_from([1, 1, 2, 3]))))
    return blocks, step, n_steps


def hand_stepped(blocks: list[Block], algorithm: str, step: float, n_steps: int) -> np.ndarray:
    """Outputs [n_steps + 1, blocks] of the scheme in the module docstring."""
    def source_value(block: Block, t: float) -> float:
        p = block.parameters
        return p["final"] if t >= p["t_step"] else p["initial"]

    def through(block: Block, state: float, inputs: list[float], t: float, dt: float) -> float:
        p = block.parameters
        if block.kind == "source":
            return source_value(block, t + dt)
        if block.kind == "gain":
            return p["k"] * inputs[0]
        if block.kind == "sum":
            return p["a"] * inputs[0] + p["b"] * inputs[1]
        target = p["K"] * inputs[0]
        return target + (state - target) * math.exp(-dt / p["T"])

    y: list[float] = []
    for block in blocks:
        p = block.parameters
        if block.kind == "source":
            y.append(source_value(block, 0.0))
        elif block.kind == "lag":
            y.append(p["y0"])
        elif block.kind == "gain":
            y.append(p["k"] * y[block.upstream[0]])
        else:
            y.append(p["a"] * y[block.upstream[0]] + p["b"] * y[block.upstream[1]])
    bus = list(y)  # what the other blocks see; y is each block's own state
    rows = [list(bus)]
    for k in range(n_steps):
        seen = bus if algorithm == "gauss-seidel" else list(bus)
        ends = k + 1 == n_steps
        for index, block in enumerate(blocks):
            if k % block.rate == 0:
                dt = min(block.rate, n_steps - k) * step
                y[index] = through(block, y[index], [seen[j] for j in block.upstream],
                                   k * step, dt)
            if (k + 1) % block.rate == 0 or ends:
                bus[index] = y[index]
        rows.append(list(bus))
    return np.array(rows)


def master_run(blocks: list[Block], names: list[str], declared: list[int],
               connection_order: list[int], algorithm: str, step: float,
               n_steps: int) -> np.ndarray:
    """The master's outputs [n_steps + 1, blocks] (columns in block order) with the components
    declared in the order ``declared`` and the connections in ``connection_order``."""
    connections = [{"from": f"{names[j]}.y", "to": f"{names[index]}.{port}"}
                   for index, block in enumerate(blocks)
                   for port, j in zip(INPUTS[block.kind], block.upstream)]
    data = {
        "system": {"name": "wiring", "step": step, "stop_time": n_steps * step,
                   "algorithm": algorithm},
        "components": {names[i]: {"model": MODELS[blocks[i].kind],
                                  "parameters": dict(blocks[i].parameters),
                                  "rate": blocks[i].rate} for i in declared},
        "connections": [connections[i] for i in connection_order],
    }
    simulation = Simulation(parse_system(data), mode="in-process")
    try:
        simulation.initialize()
        rows = [[simulation.value(name, "y") for name in names]]
        for k in range(n_steps):
            simulation.advance(k, n_steps)
            rows.append([simulation.value(name, "y") for name in names])
    finally:
        simulation.close()
    return np.array(rows)


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@bounded(100)
@given(wiring=wirings(), data=st.data())
def test_any_declaration_order_gives_the_hand_stepped_scheme(
        algorithm: str, wiring: tuple[list[Block], float, int], data: st.DataObject) -> None:
    blocks, step, n_steps = wiring
    n = len(blocks)
    labels = data.draw(st.permutations(range(n)), label="name labels")
    names = [f"block{label}" for label in labels]
    declared = data.draw(st.permutations(range(n)), label="declaration order")
    n_links = sum(len(block.upstream) for block in blocks)
    shuffled_connections = data.draw(st.permutations(range(n_links)), label="connection order")
    in_dependency_order = master_run(blocks, names, list(range(n)), list(range(n_links)),
                                     algorithm, step, n_steps)
    in_random_order = master_run(blocks, names, list(declared), list(shuffled_connections),
                                 algorithm, step, n_steps)
    np.testing.assert_array_equal(in_random_order, in_dependency_order)
    expected = hand_stepped(blocks, algorithm, step, n_steps)
    np.testing.assert_allclose(in_random_order, expected, rtol=1e-12, atol=1e-12)


def test_jacobi_and_gauss_seidel_differ_on_a_chain_by_one_step_per_link() -> None:
    """The two schemes are told apart: a source feeding three gains in a chain reaches the end
    of the chain at once under Gauss–Seidel and three steps later under Jacobi."""
    blocks = [Block("source", {"initial": 0.0, "final": 1.0, "t_step": 0.5e-3}, ()),
              Block("gain", {"k": 2.0}, (0,)), Block("gain", {"k": 3.0}, (1,)),
              Block("gain", {"k": 0.5}, (2,))]
    names = ["s", "g1", "g2", "g3"]
    seidel = master_run(blocks, names, [3, 2, 1, 0], [2, 1, 0], "gauss-seidel", 1e-3, 6)
    jacobi = master_run(blocks, names, [3, 2, 1, 0], [2, 1, 0], "jacobi", 1e-3, 6)
    np.testing.assert_array_equal(seidel[:, 3], [0, 3, 3, 3, 3, 3, 3])
    np.testing.assert_array_equal(jacobi[:, 3], [0, 0, 0, 0, 3, 3, 3])
