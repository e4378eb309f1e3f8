"""The operator's console on the rig emulator (``ccpp-cosim rig-emulator --pty``), driven in a
headless Chromium and paced to real time as the console always paces a rig: an emergency stop
and a closed tab each leave the rig in its safe state, as the rig itself reports it."""

from __future__ import annotations

import contextlib
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest

pytest.importorskip("bokeh")
from ccpp_cosim.console.browser import HeadlessPanel, chromium_available  # noqa: E402

if (missing := chromium_available()) is not None:
    pytest.skip(f"no headless browser: {missing}", allow_module_level=True)

from console_support import applied_step, console, latest, wait_sim  # noqa: E402

from ccpp_cosim.cli import main  # noqa: E402
from ccpp_cosim.console.commands import checked  # noqa: E402
from ccpp_cosim.console.replay import replay_text  # noqa: E402
from ccpp_cosim.master import load_system, read_results  # noqa: E402
from ccpp_cosim.systems import resolve  # noqa: E402


@pytest.fixture
def emulator() -> Iterator[str]:
    process = subprocess.Popen([sys.executable, "-m", "ccpp_cosim.cli", "rig-emulator",
                                "--pty"], stdout=subprocess.PIPE, text=True)
    try:
        yield process.stdout.readline().strip()
    finally:
        process.terminate()
        process.wait(20)


def rig_state(device: str) -> str:
    lines = subprocess.run([sys.executable, "-m", "ccpp_cosim.cli", "rig-status", device],
                           capture_output=True, text=True, timeout=60).stdout
    return next(line for line in lines.splitlines() if "state" in line)


def rig_tolerant(system):
    """The system with a rig link that rides out a loaded machine: the emulator's plant
    runs in another process, which a machine shared by many jobs may not schedule for tens of
    milliseconds (a real rig answers at once)."""
    hil = replace(system.hil, parameters={**system.hil.parameters, "timeout": 0.5,
                                          "max_link_errors": 10, "watchdog_timeout": 2.0})
    return system.with_changes(hil=hil)


def tolerant_system_file(tmp_path: Path) -> str:
    system = tmp_path / "ccpp-loaded-link.toml"
    system.write_text(replay_text(rig_tolerant(load_system(resolve("ccpp"))), [], 10.0))
    return str(system)


@contextlib.contextmanager
def hil_console(tmp_path: Path, device: str, *options: str) -> Iterator[tuple]:
    """A console on the rig, armed at 300 rpm, with its page open."""
    # The page first: a browser starting on a loaded machine could hold the host up for
    # longer than the rig's watchdog (0.5 s) allows.
    session, server = console(tmp_path / "hil", tolerant_system_file(tmp_path), "--hil",
                              device, *options, start=False)
    panel = HeadlessPanel(server.url)
    try:
        session.start()
        wait_sim(session, 0.1, timeout=300)
        panel.click("arm")
        panel.type_into("rpm", "300")
        applied_step(session, "rpm")
        wait_sim(session, 0.3)
        assert latest(session, "rig.rig_state") == 2.0  # RUNNING
        assert latest(session, "controller.enable") == 1.0
        yield session, server, panel
    finally:
        panel.close()
        session.stop()
        session.join(30)
        server.shutdown()


def test_emergency_stop_on_the_rig_makes_it_report_its_safe_state(tmp_path: Path,
                                                                 emulator: str) -> None:
    with hil_console(tmp_path, emulator) as (session, _, panel):
        panel.click("estop")
        assert session.join(30)
        step = applied_step(session, "estop")
        assert session.t == session.system.start_time + step * session.system.step
        assert session.error is None
    assert "IDLE" in rig_state(emulator)
    # the replay is the simulated system: the plant models in place of the rig
    replay = load_system(session.out_dir / "replay.toml")
    assert {"bldc", "linkage", "propeller"} <= {c.name for c in replay.components}
    gains = session.system.component("controller").parameters  # the [hil] table's
    assert replay.component("controller").parameters["speed_kp"] == gains["speed_kp"]
    assert replay.stop_time == session.t


def test_a_closed_tab_during_a_rig_run_makes_the_rig_safe(tmp_path: Path,
                                                          emulator: str) -> None:
    with hil_console(tmp_path, emulator, "--silence", "1") as (session, _, panel):
        panel.close()
        assert session.join(30)
        stop = next(e for e in session.log if e.action == "estop")
        assert "silent" in stop.client
        assert session.error is None
    assert "IDLE" in rig_state(emulator)


#: The rig emulator's plant is the default system's own models, stepped in lockstep with the
#: link (each command advances it by the step), so the replay differs from the rig run only by
#: what the wire does to the controller's readings: the Hall speed rounded to 0.01 rpm and the
#: potentiometers to 1 mV (PROTOCOL.md). The speed loop carries that rounding as a measurement
#: error of at most 0.005 rpm; through the PI it stays of that order, far below one rpm (the
#: rig-in-the-loop run at the same step: tests/test_hil_system.py). A replay that applied an
#: operator action one 2 ms step late differs by far more: the setpoint step to 350 rpm moved
#: by one step gave 9 rpm largest (0.9 rpm RMS), the arming moved by one step 160 rpm.
REPLAY_SPEED_TOLERANCE_RPM = 0.5


def test_a_rig_run_and_its_simulated_replay_compare_within_the_wire_resolution(
        tmp_path: Path, emulator: str, capsys: pytest.CaptureFixture) -> None:
    # Commands straight into the session (the page's part is tested above): no browser
    # beside the rig, so that the run is short and its pacing not disturbed.
    session, server = console(tmp_path / "hil", tolerant_system_file(tmp_path), "--hil",
                              emulator, "--silence", "60", start=False)
    try:
        session.seat.claim("test")
        session.start()
        wait_sim(session, 0.1, timeout=300)
        for name, values, seconds in (("arm", {}, 0.0), ("rpm", {"rpm": 300.0}, 0.6),
                                      ("rpm", {"rpm": 350.0}, 0.4)):
            assert session.submit(checked(name, values, "test")) is None
            wait_sim(session, seconds)
    finally:
        session.stop()
        assert session.join(30)
        server.shutdown()
    assert session.error is None
    rig_run, replay_run = session.out_dir, tmp_path / "replay"
    assert main(["run", str(rig_run / "replay.toml"), "--mode", "in-process", "--out",
                 str(replay_run), "--no-plots", "--no-progress"]) == 0
    capsys.readouterr()
    speed = "controller.hall_speed_rpm"
    assert main(["compare", str(rig_run), str(replay_run), "--signals", speed, "--no-plots",
                 "--out", str(tmp_path / "compare")]) == 0
    table = capsys.readouterr().out
    row = next(line for line in table.splitlines() if f"| {replay_run.name} |" in line)
    *_, rms, largest = [cell.strip() for cell in row.strip().strip("|").split("|")]
    assert float(largest) < REPLAY_SPEED_TOLERANCE_RPM, table
    assert float(rms) < REPLAY_SPEED_TOLERANCE_RPM, table
    # the comparison covers the operator's run: the spin-up to 300 rpm and the step to 350
    recorded = read_results(rig_run / f"{session.system.name}.csv")[0]
    assert recorded["time"][-1] > session.t - 2 * session.system.decimation * session.system.step
    assert recorded[speed].max() > 320.0
