"""Tests that killed survivors of the mutation runs of the master's native stepping
(ccpp_cosim/master/native_step.py, issue #19; docs/mutation.md)."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest
from test_master_stepper import _counter_chain, _run

from ccpp_cosim.master import SimulationError, read_results
from ccpp_cosim.master import native_step


@pytest.mark.parametrize("failing", ["n2", "n3"])
def test_a_step_failing_in_a_jacobi_batch_names_that_fmu(
        native_fmu: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, failing: str) -> None:
    """Jacobi: the batch sets every FMU's inputs, then steps them all, then gets every output,
    so the failed operation's position is phase * n + FMU (Gauss-Seidel's is FMU * 3 + phase).
    The second or third FMU's doStep failing is named as the one-call-at-a-time path names it,
    at the same time, with the rows up to the step before."""
    data = _counter_chain(native_fmu, "jacobi", **{failing: {"fail_time": 0.3, "fail_status": 3}})
    batched = _failed_run(data, tmp_path / "batched", True, monkeypatch)
    single = _failed_run(data, tmp_path / "single", False, monkeypatch)
    assert str(batched) == str(single) and "doStep returned Error" in str(batched)
    assert batched.component == failing and batched.time == pytest.approx(0.3)
    assert read_results(tmp_path / "batched" / "chain.csv")[0]["time"][-1] == pytest.approx(0.3)
    assert ((tmp_path / "batched" / "chain.csv").read_bytes()
            == (tmp_path / "single" / "chain.csv").read_bytes())


def _failed_run(data: dict, out: Path, batched: bool,
                monkeypatch: pytest.MonkeyPatch) -> SimulationError:
    """The error a run of ``data`` that must fail ends in."""
    with pytest.raises(SimulationError) as caught:
        _run(data, out, batched, monkeypatch)
    return caught.value


def test_a_compiler_that_fails_is_named_with_its_last_line(
        native_fmu: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        caplog: pytest.LogCaptureFixture) -> None:
    """A compiler that exits with an error: the run goes on one call at a time, and the one
    logged line names the compiler and the last line it printed (why there is no stepper)."""
    compiler = tmp_path / "broken-cc"
    compiler.write_text("#!/bin/sh\necho 'warning: something first' >&2\n"
                        "echo 'fatal error: fmi2FunctionTypes.h: No such file' >&2\nexit 1\n")
    compiler.chmod(0o755)
    monkeypatch.setattr(native_step, "stepper_cache_root", lambda: tmp_path / "stepper-cache")
    monkeypatch.setenv("CC", str(compiler))
    native_step.forget_stepper()
    try:
        with caplog.at_level(logging.WARNING):
            simulation, _ = _run(_counter_chain(native_fmu, "gauss-seidel"), tmp_path / "run",
                                 True, monkeypatch)
    finally:
        native_step.forget_stepper()
    assert simulation.native_batches == []
    said = [r.getMessage() for r in caplog.records if "native stepper" in r.getMessage()]
    assert len(said) == 1 and "\n" not in said[0]
    assert f"{compiler} failed: fatal error: fmi2FunctionTypes.h: No such file" in said[0]
