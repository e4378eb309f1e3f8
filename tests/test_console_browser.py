"""The operator's console driven in a real headless Chromium, against the simulation and the rig
emulator: what the operator does on the page reaches the controller, the plant answers as its
own models say, the emergency stop and the access rules hold, and the recorded run replays.

The simulated console runs faster than real time (these tests do not need the wall clock); the
rig runs are paced to real time, as the console always paces a rig.
"""

from __future__ import annotations

import contextlib
import csv
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("bokeh")
from ccpp_cosim.console.browser import HeadlessPanel, chromium_available  # noqa: E402

if (missing := chromium_available()) is not None:
    pytest.skip(f"no headless browser: {missing}", allow_module_level=True)

from ccpp_cosim.cli import parser  # noqa: E402
from ccpp_cosim.cli.console import open_console  # noqa: E402
from ccpp_cosim.linkage.actuator import PULSES_PER_INCH  # noqa: E402
from ccpp_cosim.linkage.kinematics import inverse  # noqa: E402
from ccpp_cosim.console.replay import replay_text  # noqa: E402
from ccpp_cosim.master import load_system  # noqa: E402
from ccpp_cosim.systems import resolve  # noqa: E402

DEADBAND_IN = 0.001          # the controller's pitch deadband half-width [in]
#: README: the speed settles within 1 % of the setpoint and stays there.
SPEED_TOLERANCE = 0.01


def console(out: Path, *options: str, start: bool = True):
    args = parser().parse_args(["console", "--mode", "in-process", "--port", "0",
                                "--out", str(out), *options])
    session, server = open_console(args)
    if start:
        session.start()
    return session, server


def wait_sim(session, seconds: float, timeout: float = 120.0) -> None:
    """Until the run has advanced ``seconds`` of simulated time."""
    end = session.t + seconds
    deadline = time.monotonic() + timeout
    while session.t < end:
        assert session.running(), f"the run ended: {session.error}"
        assert time.monotonic() < deadline, f"the run did not reach t = {end} s"
        time.sleep(0.02)


def latest(session, signal: str) -> float:
    row = session.ring.latest()
    return float(row[2 + session.signals.index(signal)])


def rows_between(session, t_from: float, t_to: float) -> np.ndarray:
    rows, _, _ = session.ring.since(0)
    return rows[(rows[:, 0] >= t_from - 1e-12) & (rows[:, 0] <= t_to + 1e-12)]


def column(session, rows: np.ndarray, signal: str) -> np.ndarray:
    return rows[:, 2 + session.signals.index(signal)]


def applied_step(session, action: str) -> int:
    """The base step at which the last ``action`` was applied."""
    for _ in range(1500):
        steps = [e.step for e in session.log if e.action == action]
        if steps:
            return steps[-1]
        time.sleep(0.02)
    raise AssertionError(f"no {action} reached the controller")


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple]:
    out = tmp_path_factory.mktemp("console") / "run"
    session, server = console(out, "--speed", "10", "--silence", "5")
    panel = HeadlessPanel(server.url)
    wait_sim(session, 0.05, timeout=300)  # the first steps load the models' compiled kernels
    try:
        yield session, server, panel
    finally:
        panel.close()
        session.stop()
        session.join(60)
        server.shutdown()


def test_collective_bar_is_reached_within_the_linkage_quantisation(sim) -> None:
    session, _, panel = sim
    panel.click("arm")
    handle = panel.find("slider_collective", ".noUi-handle")
    from selenium.webdriver.common.action_chains import ActionChains

    ActionChains(panel.driver).drag_and_drop_by_offset(handle, 60, 0).perform()
    target = panel.wait_for(lambda: panel.value("slider_collective", "value_throttled"), 10,
                            "the slider to move")
    assert 5.0 < target <= 29.0
    # The linkage's own inverse kinematics: the actuator displacements of that setting.
    wanted = inverse(target, 0.0, 0.0)
    tolerance = DEADBAND_IN + 1.0 / PULSES_PER_INCH

    def reached() -> bool:
        return all(abs(latest(session, f"controller.L_measured_{j}") - wanted[j - 1])
                   <= tolerance + 4e-5 for j in (1, 2, 3))

    deadline = time.monotonic() + 60
    while not reached():
        assert time.monotonic() < deadline, "the linkage did not reach the slider's setting"
        time.sleep(0.05)
    wait_sim(session, 0.05)
    for j in (1, 2, 3):  # the linkage's actuators themselves, not the controller's estimate
        pulses = latest(session, f"linkage.pulses_{j}")
        assert abs(pulses / PULSES_PER_INCH - wanted[j - 1]) <= tolerance
    assert abs(latest(session, "linkage.collective") - target) < 0.15
    def shown() -> bool:
        text = panel.text("reached_collective")
        return "—" not in text and abs(float(text.split()[1].rstrip("°")) - target) < 0.15
    panel.wait_for(shown, 30, "the page to show the setting reached")


def test_manual_jog_moves_an_actuator_by_the_pulses_asked(sim) -> None:
    session, _, panel = sim
    panel.click_label("pitch_mode", "manual")
    panel.wait_for(lambda: session.state.pitch_manual, 10, "manual pitch")
    wait_sim(session, 0.05)
    before = latest(session, "linkage.pulses_2")
    panel.type_into("jog_pulses_2", "37")
    panel.click_label("jog_dir_2", "retract")
    panel.wait_for(lambda: panel.value("jog_pulses_2", "value") == 37, 5, "the pulse count")
    panel.click("jog_2")
    step = applied_step(session, "jog")
    wait_sim(session, 0.2)
    assert latest(session, "linkage.pulses_2") - before == -37
    assert step > 0


def test_desired_rpm_is_held_within_the_stated_tolerance(sim) -> None:
    session, _, panel = sim
    panel.type_into("rpm", "450")
    step = applied_step(session, "rpm")
    t_set = session.system.start_time + step * session.system.step
    wait_sim(session, max(0.0, t_set + 1.5 - session.t))
    rows = rows_between(session, t_set + 1.0, t_set + 1.5)
    speed = column(session, rows, "bldc.speed_rpm")
    assert len(speed) > 100
    assert abs(speed.mean() - 450.0) <= SPEED_TOLERANCE * 450.0
    assert speed.std() <= SPEED_TOLERANCE * 450.0


def test_escape_key_is_an_emergency_stop_within_one_step(sim) -> None:
    session, _, panel = sim
    assert latest(session, "controller.enable") == 1.0
    panel.key("\ue00c")  # Escape
    step = applied_step(session, "estop")
    wait_sim(session, 0.02)
    h, t0 = session.system.step, session.system.start_time
    rows = rows_between(session, t0 + step * h, t0 + (step + 1) * h)
    before, after = rows[0], rows[-1]
    assert column(session, before[None], "controller.enable")[0] == 1.0
    for signal in ("controller.enable", "controller.v_ref", *(f"controller.pulse_rate_{j}"
                                                             for j in (1, 2, 3))):
        assert column(session, after[None], signal)[0] == 0.0, signal
    assert not session.state.armed and session.state.estopped
    panel.wait_for(lambda: "E-STOP" in panel.text("status"), 20, "the page to show E-STOP")


def test_a_second_client_watches_but_cannot_command(sim) -> None:
    session, server, _ = sim
    second = HeadlessPanel(server.url)
    try:
        second.wait_for(lambda: "read-only" in second.text("status"), 30, "read-only")
        assert second.find("arm", "button").get_attribute("disabled") is not None
        # Past the disabled widget: the page's own model changed, as a hostile page could.
        second.driver.execute_script(
            "Bokeh.documents[0].get_model_by_name('rpm').value = 600")
        second.wait_for(lambda: "refused" in second.text("message"), 30, "the refusal")
        wait_sim(session, 0.05)
        assert session.state.setpoint_rpm == 0.0
        assert not any(e.action == "rpm" and e.values == {"rpm": 600.0} for e in session.log)
    finally:
        second.close()


def _read(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open(newline="") as handle:
        rows = list(csv.reader(handle))
    return rows[0], np.array(rows[1:], dtype=float)


def test_the_recorded_run_replays_with_the_same_results(sim, tmp_path: Path) -> None:
    session, _, panel = sim
    panel.click("stop")
    assert session.join(60)
    assert session.error is None
    replay = session.out_dir / "replay.toml"
    subprocess.run([sys.executable, "-m", "ccpp_cosim.cli", "run", str(replay), "--mode",
                    "in-process", "--out", str(tmp_path / "replay"), "--no-plots",
                    "--no-progress"], check=True, capture_output=True, timeout=600)
    head, live = _read(session.out_dir / f"{session.system.name}.csv")
    replay_head, again = _read(tmp_path / "replay" / f"{session.system.name}-replay.csv")
    assert head == replay_head
    n = len(live)
    assert n > 1000 and len(again) >= n
    assert np.array_equal(live, again[:n])
    actions = {e.action for e in session.log}
    assert {"arm", "setting", "pitch_mode", "jog", "rpm", "estop", "stop"} <= actions


# ---------------------------------------------------------------- with the rig emulator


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


@contextlib.contextmanager
def hil_console(tmp_path: Path, device: str, *options: str) -> Iterator[tuple]:
    """A console on the rig, armed at 300 rpm, with its page open."""
    # The page first: a browser starting on a loaded machine could hold the host up for
    # longer than the rig's watchdog (0.5 s) allows.
    system = tmp_path / "ccpp-loaded-link.toml"
    system.write_text(replay_text(rig_tolerant(load_system(resolve("ccpp"))), [], 10.0))
    session, server = console(tmp_path / "hil", str(system), "--hil", device, *options,
                              start=False)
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
