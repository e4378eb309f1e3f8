"""The console's parts that need no browser: the checks on what a page sends, the command queue,
the arm gate and jogs, the ring buffer, the replay file, the token and the control seat, and the
command line's bad options (each one line, nothing left on disk)."""

from __future__ import annotations

import math
import threading
import tomllib
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("bokeh")

from ccpp_cosim.cli import main  # noqa: E402
from ccpp_cosim.console.access import ControlSeat, check_token, token_matches  # noqa: E402
from ccpp_cosim.console.commands import (Action, CommandQueue, ConsoleInputError,  # noqa: E402
                                         checked)
from ccpp_cosim.console.replay import replay_text  # noqa: E402
from ccpp_cosim.console.ring import RingBuffer  # noqa: E402
from ccpp_cosim.console.state import OperatorState  # noqa: E402
from ccpp_cosim.master import load_system  # noqa: E402
from ccpp_cosim.master.spec import Event, parse_system  # noqa: E402
from ccpp_cosim.systems import resolve  # noqa: E402

H = 0.002  # s, the default system's communication step


@pytest.mark.parametrize(("name", "values", "says"), [
    ("setting", {"name": "collective", "deg": 30.0}, "deg = 30.0 is outside -29 to 29 deg"),
    ("setting", {"name": "cyclic2", "deg": float("nan")}, "deg = nan is outside"),
    ("setting", {"name": "tilt", "deg": 1.0}, "name = 'tilt' is not a blade setting"),
    ("jog", {"actuator": 4, "pulses": 10, "direction": 1, "rate": 100.0},
     "actuator = 4 is outside 1 to 3"),
    ("jog", {"actuator": 1, "pulses": 2.5, "direction": 1, "rate": 100.0},
     "pulses = 2.5 must be a whole number"),
    ("jog", {"actuator": 1, "pulses": 10, "direction": 0, "rate": 100.0},
     "direction = 0 must be +1 (extend) or -1 (retract)"),
    ("jog", {"actuator": 1, "pulses": 10, "direction": 1, "rate": 5000.0},
     "rate = 5000.0 is outside 1 to 3200 pulse/s"),
    ("rpm", {"rpm": "fast"}, "rpm = 'fast' must be a number [rpm]"),
    ("rpm", {"rpm": None}, "rpm = None must be a number"),
    ("knob", {"volts": 10.5}, "volts = 10.5 is outside 0 to 10 V"),
    ("gains", {"kp": -1.0}, "kp = -1.0 is outside 0 to 1000 V/rpm"),
    ("gains", {}, "gains: give kp, ki or kd"),
    ("pitch_mode", {"manual": "yes"}, "manual = 'yes' must be true or false"),
    ("side_force", {"magnitude": 60.0, "direction_deg": 0.0}, "magnitude = 60.0 is outside"),
    ("speed", {"factor": 0.0}, "factor = 0.0 is outside"),
    ("launch", {}, "unknown action 'launch'"),
])
def test_a_bad_value_from_a_page_is_one_line_naming_it(name: str, values: dict,
                                                       says: str) -> None:
    with pytest.raises(ConsoleInputError) as error:
        checked(name, values)
    message = str(error.value)
    assert says in message and "\n" not in message


def test_good_values_are_converted_to_their_types() -> None:
    action = checked("jog", {"actuator": 2.0, "pulses": 37.0, "direction": -1, "rate": "2000"})
    assert action.values == {"actuator": 2, "pulses": 37, "direction": -1, "rate": 2000.0}
    assert isinstance(action.values["pulses"], int)


def test_the_queue_hands_over_everything_in_order_without_blocking() -> None:
    queue = CommandQueue()
    assert queue.take_all() == [] and queue.wait(0.0) is False
    sent = [Action("rpm", {"rpm": float(k)}) for k in range(500)]

    def page() -> None:
        for action in sent:
            queue.put(action)
    threads = [threading.Thread(target=page)]
    threads[0].start()
    taken: list[Action] = []
    while len(taken) < len(sent):
        queue.wait(0.1)
        taken += queue.take_all()
    threads[0].join()
    assert taken == sent


def _gains() -> dict[str, float]:
    return {"speed_kp": 0.0044, "speed_ki": 0.24, "speed_kd": 0.0}


def test_disarmed_the_controller_gets_the_safe_inputs_whatever_was_asked() -> None:
    state = OperatorState(gains=_gains())
    for name, values in (("rpm", {"rpm": 450.0}), ("speed_mode", {"manual": True}),
                         ("knob", {"volts": 4.0}), ("setting", {"name": "collective",
                                                                "deg": 20.0})):
        assert state.apply(checked(name, values), 0, H) is None
    inputs = state.controller_inputs()
    # speed PID held in reset (drive disabled, reference at its minimum), pitch held
    assert inputs["speed_reset"] is True and inputs["pitch_manual"] is True
    assert all(inputs[f"manual_pulse_rate_{j}"] == 0.0 for j in (1, 2, 3))
    state.apply(checked("arm"), 1, H)
    inputs = state.controller_inputs()
    assert inputs["speed_reset"] is False and inputs["pitch_manual"] is False
    assert inputs["speed_knob_V"] == 4.0 and inputs["collective_cmd"] == 20.0
    state.apply(checked("estop"), 2, H)
    inputs = state.controller_inputs()
    assert inputs["speed_reset"] is True and state.estopped
    # the speed demands are cleared: arming again does not restart the motor by itself
    assert inputs["speed_setpoint_rpm"] == 0.0 and inputs["speed_knob_V"] == 0.0


def test_a_jog_runs_whole_steps_whose_pulses_add_up_to_those_asked() -> None:
    state = OperatorState(gains=_gains())
    assert "disarmed" in state.apply(checked("jog", {"actuator": 1, "pulses": 37,
                                                     "direction": 1, "rate": 2000.0}), 0, H)
    state.apply(checked("arm"), 0, H)
    assert "automatic" in state.apply(checked("jog", {"actuator": 1, "pulses": 37,
                                                      "direction": 1, "rate": 2000.0}), 0, H)
    state.apply(checked("pitch_mode", {"manual": True}), 0, H)
    for pulses, rate in ((37, 2000.0), (7, 3200.0), (1, 3200.0), (4480, 3200.0), (500, 1.0)):
        state.apply(checked("jog", {"actuator": 3, "pulses": pulses, "direction": -1,
                                    "rate": rate}), 10, H)
        jog = state.jogs[3]
        steps = jog.end_step - 10
        assert math.isclose(jog.rate * steps * H, pulses, rel_tol=1e-12)
        assert jog.rate <= 3200.0
        assert state.controller_inputs()["manual_direction_3"] == -1
        assert not state.end_jogs(jog.end_step - 1) and state.end_jogs(jog.end_step)
        assert state.controller_inputs()["manual_pulse_rate_3"] == 0.0


def test_the_side_force_pad_gives_the_components_of_magnitude_and_direction() -> None:
    state = OperatorState(gains=_gains())
    state.apply(checked("side_force", {"magnitude": 5.0, "direction_deg": 120.0}), 0, H)
    inputs = state.controller_inputs()
    assert math.isclose(inputs["force_y_cmd"], -2.5, abs_tol=1e-12)
    assert math.isclose(inputs["force_z_cmd"], 5.0 * math.sqrt(3) / 2, rel_tol=1e-12)


def test_the_ring_keeps_the_newest_rows_and_counts_what_a_slow_reader_missed() -> None:
    ring = RingBuffer(["a", "b"], capacity=4)
    assert ring.latest() is None
    for k in range(6):
        ring.append(k * H, 100.0 + k, np.array([k, -k], dtype=float))
    rows, seen, missed = ring.since(0)
    assert seen == 6 and missed == 2
    assert rows[:, 0].tolist() == [2 * H, 3 * H, 4 * H, 5 * H]
    assert ring.column(rows, "b").tolist() == [-2, -3, -4, -5]
    rows, seen, missed = ring.since(5)
    assert rows[:, 2].tolist() == [5] and missed == 0
    with pytest.raises(ValueError, match="capacity = 0"):
        RingBuffer(["a"], capacity=0)


def test_the_replay_file_is_the_system_with_the_operator_events(tmp_path: Path) -> None:
    system = load_system(resolve("ccpp"))
    t = 0.002 * 617  # a communication point as the console computes it
    events = [Event(0.0, ("controller", "speed_reset"), True),
              Event(t, ("controller", "speed_setpoint_rpm"), 450.0),
              Event(t, ("controller", "manual_direction_2"), -1),
              Event(t, ("controller", "speed_kp"), 0.0011)]
    text = replay_text(system, events, stop_time=2.5, comment="two\nlines")
    data = tomllib.loads(text)
    again = parse_system(data, tmp_path / "replay.toml")
    assert again.name == "ccpp-replay" and again.stop_time == 2.5
    assert again.step == system.step and again.connections == system.connections
    assert [(e.time, e.target, e.value) for e in again.events] == [
        (e.time, e.target, e.value) for e in events]
    assert again.events[1].time == t  # the float written exactly
    assert again.outputs == system.outputs and again.hil == system.hil
    assert [c.parameters for c in again.components] == [c.parameters
                                                        for c in system.components]


def test_the_token_check() -> None:
    check_token("127.0.0.1", None)
    with pytest.raises(ValueError, match="needs --token"):
        check_token("0.0.0.0", None)
    with pytest.raises(ValueError, match="at least 16"):
        check_token("0.0.0.0", "short")
    check_token("192.168.1.5", "a-long-enough-token")
    assert token_matches("a-long-enough-token", "a-long-enough-token")
    assert not token_matches("a-long-enough-token", "a-long-enough-tokeN")
    assert not token_matches("a-long-enough-token", None)


def test_one_client_holds_the_seat_until_it_leaves_or_goes_silent() -> None:
    now = [0.0]
    seat = ControlSeat(silence=1.0, clock=lambda: now[0])
    assert seat.claim("a") and not seat.claim("b")
    now[0] = 0.9
    seat.heard("a")
    seat.heard("b")          # a watcher's heartbeat does not give it the seat
    now[0] = 1.8
    assert not seat.claim("b") and seat.silent_for() == pytest.approx(0.9)
    now[0] = 2.0
    assert seat.claim("b") and not seat.holds("a")
    seat.release("a")        # not the holder: nothing happens
    assert seat.holds("b")
    seat.release("b")
    assert seat.holder is None and seat.silent_for() is None
    with pytest.raises(ValueError, match="silence"):
        ControlSeat(silence=0.0)


@pytest.mark.parametrize(("argv", "says"), [
    (["--host", "0.0.0.0"], "--host 0.0.0.0: serving beyond 127.0.0.1 needs --token"),
    (["--speed", "0"], "--speed 0.0: must be above 0"),
    (["--speed", "nan"], "--speed nan: must be above 0"),
    (["--port", "70000"], "--port 70000: must be 0 to 65535"),
    (["--hil", "loop://", "--paused"], "--speed and --paused are for simulation"),
    (["--silence", "-1"], "--silence -1.0: must be a positive number"),
    (["--scenario", "thesis-altitude"], "has no component 'controller'"),
])
def test_a_bad_option_is_one_line_and_leaves_nothing(argv: list[str], says: str,
                                                     tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    assert main(["console", "--mode", "in-process", "--out", str(out), *argv]) == 1
    err = capsys.readouterr().err.strip()
    assert says in err and "\n" not in err
    assert not out.exists()


def test_the_switch_interval_is_the_consoles_while_any_steps_and_restored_after() -> None:
    import sys

    from ccpp_cosim.console.session import SWITCH_INTERVAL, _SwitchInterval

    outside = sys.getswitchinterval()
    sys.setswitchinterval(0.004)
    try:
        switch = _SwitchInterval()
        switch.enter()
        switch.enter()
        assert sys.getswitchinterval() == pytest.approx(SWITCH_INTERVAL)
        switch.leave()  # one console still steps
        assert sys.getswitchinterval() == pytest.approx(SWITCH_INTERVAL)
        switch.leave()
        assert sys.getswitchinterval() == pytest.approx(0.004)
    finally:
        sys.setswitchinterval(outside)
