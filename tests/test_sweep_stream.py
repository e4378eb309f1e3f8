"""What the client of a long sweep keeps and shows, without a cluster: the results table keeps
no row in memory (the file is the record), a retried run's row replaces its failure, and the
progress bar's runs per minute and estimated end follow from the runs done and the clock."""

from __future__ import annotations

import tracemalloc
from datetime import datetime, timezone
from pathlib import Path
from types import SimpleNamespace

import pytest

from ccpp_cosim.sweep import engine, read_table
from ccpp_cosim.sweep.table import ResultTable, table_columns

COLUMNS = table_columns(["lag.K", "lag.T"], ["y_end", "settle"])


def row(k: int, status: str = "ok") -> dict[str, object]:
    return {"run_id": f"{k:016x}", "lag.K": 1.0 + k, "lag.T": 0.1, "y_end": 0.5 * k,
            "settle": 0.39, "status": status, "message": "" if status == "ok" else "T < 0: no",
            "steps": 1000, "wall_time_s": 0.0123}


def test_the_table_keeps_no_row_in_memory_as_runs_are_appended(tmp_path: Path) -> None:
    # A kept row costs about a kilobyte (a dict of ten strings): 2000 of them would be 2 MB.
    table = ResultTable(tmp_path / "results.csv", COLUMNS)
    tracemalloc.start()
    try:
        for k in range(200):
            table.append(row(k))
        before = tracemalloc.get_traced_memory()[0]
        for k in range(200, 2200):
            table.append(row(k))
        grown = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    assert grown < 20 * 2000, f"{grown / 2000:.0f} bytes kept per row"
    table.finish(f"{k:016x}" for k in range(2200))
    assert read_table(tmp_path / "results.csv")["y_end"].tolist() == [0.5 * k for k in range(2200)]


def test_a_retried_run_replaces_its_failed_row_and_the_order_is_the_sweeps(tmp_path: Path) -> None:
    path = tmp_path / "results.csv"
    first = ResultTable(path, COLUMNS)
    for k in (2, 0, 1):
        first.append(row(k, "error" if k == 1 else "ok"))
    first.finish(f"{k:016x}" for k in range(3))
    again = ResultTable(path, COLUMNS)
    assert again.done(retry_failed=True) == {f"{k:016x}" for k in (0, 2)}
    assert again.done() == {f"{k:016x}" for k in range(3)}
    again.append(row(1))
    again.append({**row(7), "run_id": "another-sweeps"})
    again.finish(f"{k:016x}" for k in range(3))
    final = read_table(path)
    assert final["run_id"].tolist() == [f"{k:016x}" for k in range(3)] + ["another-sweeps"]
    assert final["status"].tolist() == ["ok"] * 4
    assert final["y_end"].tolist() == [0.0, 0.5, 1.0, 3.5]


def test_the_progress_bar_shows_runs_per_minute_and_the_estimated_end(
        monkeypatch: pytest.MonkeyPatch) -> None:
    clock = [0.0]
    epoch = 1_800_000_000.0  # the wall clock when the bar starts [s since 1970, UTC]
    monkeypatch.setattr(engine, "_time", SimpleNamespace(
        perf_counter=lambda: clock[0], time=lambda: epoch + clock[0],
        strftime=engine._time.strftime, gmtime=engine._time.gmtime))
    bar = engine._Progress(total=10, name="t", enabled=True)
    try:
        clock[0] = 120.0  # 4 runs in 2 min: 2 per minute, 6 left -> 3 min more
        for ok in (True, True, False, True):
            bar.update(ok)
        end = datetime.fromtimestamp(epoch + 300.0, timezone.utc).strftime("%H:%M:%S")
        assert bar.bar.postfix == f"2.0 runs/min, ends ~{end} UTC, 1 failed"
        assert bar.bar.n == 4 and bar.failed == 1
    finally:
        bar.close()
