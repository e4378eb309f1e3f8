"""The operator's console driven in a real headless Chromium, on the simulation: what the
operator does on the page reaches the controller, the plant answers as its own models say, the
emergency stop and the access rules hold, and the recorded run replays. The console runs faster
than real time (these tests do not need the wall clock). Each test sets up what it needs (any
order). The rig's side: tests/test_console_rig.py."""

from __future__ import annotations

import csv
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("bokeh")
from ccpp_cosim.console.browser import HeadlessPanel, chromium_available  # noqa: E402

if (missing := chromium_available()) is not None:
    pytest.skip(f"no headless browser: {missing}", allow_module_level=True)

from console_support import (applied_step, column, console, latest,  # noqa: E402
                             rows_between, wait_sim)
from ccpp_cosim.linkage.actuator import PULSES_PER_INCH  # noqa: E402
from ccpp_cosim.linkage.kinematics import inverse  # noqa: E402

DEADBAND_IN = 0.001          # the controller's pitch deadband half-width [in]
#: README: the speed settles within 1 % of the setpoint and stays there.
SPEED_TOLERANCE = 0.01


def armed(session, panel) -> None:
    if not session.state.armed:
        panel.click("arm")
        panel.wait_for(lambda: session.state.armed, 30, "the console to arm")


def pitch(session, panel, manual: bool) -> None:
    if session.state.pitch_manual != manual:
        panel.click_label("pitch_mode", "manual" if manual else "automatic")
        panel.wait_for(lambda: session.state.pitch_manual == manual, 30, "the pitch mode")


def drag_collective(panel, pixels: int) -> float:
    """Drag the collective bar's handle; the setting it shows when let go [deg]."""
    from selenium.webdriver.common.action_chains import ActionChains

    handle = panel.find("slider_collective", ".noUi-handle")
    ActionChains(panel.driver).drag_and_drop_by_offset(handle, pixels, 0).perform()
    return panel.wait_for(lambda: panel.value("slider_collective", "value_throttled"), 10,
                          "the slider to move")


def new_setpoint(session, panel, rpm: float) -> int:
    """Type a desired speed (``rpm``, or 30 rpm less if that is the setpoint already); the base
    step it was applied at."""
    if session.state.setpoint_rpm == rpm:
        rpm -= 30.0
    done = sum(e.action == "rpm" for e in session.log)
    panel.type_into("rpm", f"{rpm:g}")
    panel.wait_for(lambda: sum(e.action == "rpm" for e in session.log) > done, 30,
                   "the setpoint to reach the controller")
    return applied_step(session, "rpm")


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
    armed(session, panel)
    pitch(session, panel, manual=False)
    target = drag_collective(panel, 60)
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
    armed(session, panel)
    pitch(session, panel, manual=True)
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
    armed(session, panel)
    step = new_setpoint(session, panel, 450.0)
    rpm = session.state.setpoint_rpm
    t_set = session.system.start_time + step * session.system.step
    wait_sim(session, max(0.0, t_set + 1.5 - session.t))
    rows = rows_between(session, t_set + 1.0, t_set + 1.5)
    speed = column(session, rows, "bldc.speed_rpm")
    assert len(speed) > 100
    assert abs(speed.mean() - rpm) <= SPEED_TOLERANCE * rpm
    assert speed.std() <= SPEED_TOLERANCE * rpm


def test_escape_key_is_an_emergency_stop_within_one_step(sim) -> None:
    session, _, panel = sim
    armed(session, panel)
    if session.state.setpoint_rpm == 0.0:
        new_setpoint(session, panel, 450.0)
        wait_sim(session, 0.3)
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
        assert session.state.setpoint_rpm != 600.0
        assert not any(e.action == "rpm" and e.values == {"rpm": 600.0} for e in session.log)
    finally:
        second.close()


def _read(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open(newline="") as handle:
        rows = list(csv.reader(handle))
    return rows[0], np.array(rows[1:], dtype=float)


def test_the_recorded_run_replays_with_the_same_results(tmp_path: Path) -> None:
    session, server = console(tmp_path / "live", "--speed", "10", "--silence", "5",
                              start=False)
    panel = HeadlessPanel(server.url)
    try:
        session.start()
        wait_sim(session, 0.05, timeout=300)
        armed(session, panel)
        new_setpoint(session, panel, 300.0)
        drag_collective(panel, 40)
        wait_sim(session, 0.3)
        panel.type_into("gain_kp", "0.005")
        panel.wait_for(lambda: session.state.gains["speed_kp"] == 0.005, 30, "the new kp")
        pitch(session, panel, manual=True)
        panel.type_into("jog_pulses_1", "25")
        panel.wait_for(lambda: panel.value("jog_pulses_1", "value") == 25, 10, "the count")
        panel.click("jog_1")
        applied_step(session, "jog")
        wait_sim(session, 0.2)
        panel.key("\ue00c")  # Escape
        applied_step(session, "estop")
        wait_sim(session, 0.1)
        panel.click("stop")
        assert session.join(60)
    finally:
        panel.close()
        session.stop()
        session.join(60)
        server.shutdown()
    assert session.error is None
    replay = session.out_dir / "replay.toml"
    subprocess.run([sys.executable, "-m", "ccpp_cosim.cli", "run", str(replay), "--mode",
                    "in-process", "--out", str(tmp_path / "replay"), "--no-plots",
                    "--no-progress"], check=True, capture_output=True, timeout=600)
    head, live = _read(session.out_dir / f"{session.system.name}.csv")
    replay_head, again = _read(tmp_path / "replay" / f"{session.system.name}-replay.csv")
    assert head == replay_head
    n = len(live)
    assert n > 200 and len(again) >= n
    assert np.array_equal(live, again[:n])
    actions = {e.action for e in session.log}
    assert {"arm", "rpm", "setting", "gains", "pitch_mode", "jog", "estop", "stop"} <= actions
