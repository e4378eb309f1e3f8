"""The speed gains of the ``[hil]`` table come from the controller's relay auto-tune run through
the link (``ccpp-cosim rig-tune``), against the emulator with a real rig's one-step delay
(``--sample-at-arrival``: lockstep, so the experiment is the same on a loaded machine).

Truth: the all-simulated run of the same system (no link, the controller's design gains) and
the README's tolerance, 1 % of the 450 rpm setpoint.
"""

from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest

from ccpp_cosim import systems
from ccpp_cosim.master import Simulation, load_system, read_results
from ccpp_cosim.master.hil import swap_in_proxy
from ccpp_cosim.master.spec import apply_values

from test_hw_proxy import REPO, start_cli_emulator, stop_cli_emulator

SETPOINT = 450.0
TOLERANCE = 0.01 * SETPOINT      # rpm, the README's
STOP = 3.0                       # s: spin-up, the pitch command at 1.0 s, then 2 s of cyclic load


@pytest.fixture(scope="module")
def system():
    return load_system(systems.resolve(None)).with_changes(stop_time=STOP)


@pytest.fixture(scope="module")
def tuned() -> dict[str, float]:
    """The gains ``rig-tune`` prints, run against the emulator with a rig's delay."""
    process, device = start_cli_emulator("--sample-at-arrival", "--baud", "1000000")
    try:
        # lockstep: its replies wait for the plant's computing, so no real-time timeout
        done = subprocess.run([sys.executable, "-m", "ccpp_cosim.cli", "rig-tune", device,
                               "--timeout", "1"],
                              cwd=REPO, capture_output=True, text=True, timeout=300)
    finally:
        err = stop_cli_emulator(process)
    assert done.returncode == 0, done.stderr
    assert "outputs safe" in err
    values = dict(re.findall(r"--set (controller\.\w+)=(\S+)", done.stdout))
    ku = float(re.search(r"Ku = (\S+) V/rpm", done.stdout).group(1))
    return {**{k: float(v) for k, v in values.items()}, "ku": ku}


def speed(system, settings: dict[str, float], tmp_path, rig: bool = True) -> tuple[np.ndarray,
                                                                                 np.ndarray]:
    spec = apply_values(system, settings, source="--set")
    if not rig:
        rows = read_results(Simulation(spec, mode="in-process").run(tmp_path, progress=False)
                            .csv)[0]
        return rows["time"], rows["bldc.hall_speed_rpm"]
    process, device = start_cli_emulator("--sample-at-arrival", "--baud", "1000000")
    try:
        # lockstep: a test of the loop, not of the watchdog (see tests/test_hil_system.py)
        hil = swap_in_proxy(spec, device, timeout=1.0, watchdog_timeout=5.0)
        rows = read_results(Simulation(hil, mode="in-process").run(tmp_path, progress=False)
                            .csv)[0]
    finally:
        stop_cli_emulator(process)
    return rows["time"], rows["rig.hall_speed_rpm"]


def test_the_hil_table_carries_the_gains_the_link_tune_gives(system, tuned) -> None:
    table = system.hil.parameters
    for name in ("controller.speed_kp", "controller.speed_ki"):
        assert table[name] == pytest.approx(tuned[name], rel=0.02), name
    assert tuned["controller.speed_kd"] == 0.0                    # PI: the speed loop's form


def test_the_tuned_loop_holds_the_setpoint_through_the_link(system, tuned, tmp_path) -> None:
    gains = {k: v for k, v in tuned.items() if k.startswith("controller.")}
    t, hil = speed(system, gains, tmp_path / "hil")
    t_sim, sim = speed(system, {}, tmp_path / "sim", rig=False)
    for start, end in ((0.6, 1.0), (2.0, STOP)):       # before the pitch command, after it
        window, window_sim = (t > start) & (t <= end), (t_sim > start) & (t_sim <= end)
        assert abs(hil[window].mean() - sim[window_sim].mean()) < TOLERANCE, (start, end)
        assert hil[window].std() < TOLERANCE, (start, end)
    # the design gains (kp 0.0044 V/rpm, for the all-simulated loop's delay) are near the
    # ultimate gain with the rig's: a gain margin Ku / kp of about 1.1, where they were seen to
    # swing; the tuned kp leaves 2.2 (Ziegler-Nichols PI: 0.45 Ku)
    assert 0.8 * tuned["ku"] < 0.0044 < 1.25 * tuned["ku"]

