"""The master at its edges, against a native C test FMU of our own (tests/native/edges): an FMU
that asks to end the run, String signals, events on every variable type, a stop time between
steps, unit conversion on connections, and every bad value reported before the first step.

The FMU echoes each input to an output at the end of every step, so what a test set is what
it reads back; ``w`` is the time at the end of the step and ``count`` the steps taken.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest

from ccpp_cosim.master import (ConnectionCheckError, Simulation, SimulationError, load_system,
                               parse_system, read_results, run_system)
from ccpp_cosim.model import Model, real, string

TESTS = Path(__file__).resolve().parent
EDGES = TESTS / "native" / "edges"
RPM_PER_RAD_S = 60 / (2 * math.pi)


@pytest.fixture(scope="module")
def edges_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The edges FMU, and the same library described as unable to vary its step."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    work = tmp_path_factory.mktemp("edges")
    library = work / "native_edges.so"
    subprocess.run(["gcc", "-shared", "-fPIC", "-O1", "-Wall", "-Werror", "-I",
                    str(Path(fmpy.__file__).parent / "c-code"), "-o", str(library),
                    str(EDGES / "native_edges.c")], check=True)
    description = (EDGES / "modelDescription.xml").read_text()
    fixed = description.replace('canHandleVariableCommunicationStepSize="true"',
                                'canHandleVariableCommunicationStepSize="false"')
    assert fixed != description
    fmus = {}
    for name, text in (("variable", description), ("fixed", fixed)):
        fmu = work / f"edges_{name}.fmu"
        with zipfile.ZipFile(fmu, "w") as archive:
            archive.writestr("modelDescription.xml", text)
            archive.write(library, "binaries/linux64/native_edges.so")
        fmus[name] = fmu
    return fmus


def system(fmu: Path, stop: float = 1.0, step: float = 0.1, **sections: object) -> dict:
    data = {"system": {"name": "edges", "step": step, "stop_time": stop},
            "components": {"a": {"fmu": str(fmu)}}}
    data.update(sections)
    return data


def _cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ccpp_cosim.cli", *args], capture_output=True,
                          text=True, timeout=120, cwd=cwd)


def test_a_native_fmu_passes_fmpy_validation(edges_fmus: dict[str, Path]) -> None:
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(edges_fmus["variable"])) == []


# --- an FMU that asks to end the run ---------------------------------------------------------

def test_fmu_that_asks_to_end_the_run_ends_it_with_its_last_step_on_disk(
        edges_fmus: dict[str, Path], tmp_path: Path) -> None:
    data = system(edges_fmus["variable"], components={
        "a": {"fmu": str(edges_fmus["variable"]), "parameters": {"end_count": 5}}})
    result = run_system(parse_system(data), tmp_path)
    assert result.status == "terminated" and result.steps == 5
    assert "a asked to end the run at t = 0.5 s" in result.message
    assert "end_count reached" in result.message
    rows = read_results(result.csv)[0]
    # every step up to and including the one the FMU finished: t = 0, 0.1, ... 0.5
    np.testing.assert_allclose(rows["time"], np.arange(6) * 0.1, atol=1e-12)
    np.testing.assert_array_equal(rows["a.count"], np.arange(6))
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["status"] == "terminated" and record["message"] == result.message


def test_fmu_that_ends_within_a_step_keeps_the_steps_before_it(
        edges_fmus: dict[str, Path], tmp_path: Path) -> None:
    data = system(edges_fmus["variable"], components={
        "a": {"fmu": str(edges_fmus["variable"]),
              "parameters": {"end_count": 5, "end_fraction": 0.5}}})
    result = run_system(parse_system(data), tmp_path)
    assert result.status == "terminated" and result.end_time == pytest.approx(0.4)
    assert "at t = 0.45 s (within the step from 0.4 s" in result.message
    rows = read_results(result.csv)[0]
    np.testing.assert_allclose(rows["time"], np.arange(5) * 0.1, atol=1e-12)


def test_cli_run_that_the_fmu_ends_exits_zero(edges_fmus: dict[str, Path], tmp_path: Path) -> None:
    path = tmp_path / "ends.toml"
    path.write_text(f"[system]\nname = 'ends'\nstep = 0.1\nstop_time = 10\n"
                    f"[components.a]\nfmu = '{edges_fmus['variable']}'\n"
                    f"parameters = {{ end_count = 3 }}\n")
    done = _cli("run", str(path), "--out", str(tmp_path / "out"), "--no-plots")
    assert done.returncode == 0, done.stderr
    assert "ended early: a asked to end the run at t = 0.3 s" in done.stdout
    assert json.loads((tmp_path / "out" / "run.json").read_text())["status"] == "terminated"


def test_a_warning_from_a_get_lets_the_run_go_on_with_the_values_read(
        edges_fmus: dict[str, Path], tmp_path: Path) -> None:
    # FMI 2.0 §2.1.3: fmi2Warning means "the result is usable", unlike Discard, Error and Fatal.
    data = system(edges_fmus["variable"], components={
        "a": {"fmu": str(edges_fmus["variable"]), "parameters": {"warn_from": 3}}})
    result = run_system(parse_system(data), tmp_path)
    assert result.status == "ok" and result.steps == 10, result.message
    rows = read_results(result.csv)[0]
    np.testing.assert_allclose(rows["time"], np.arange(11) * 0.1, atol=1e-12)
    np.testing.assert_allclose(rows["a.w"], rows["time"], atol=1e-12)  # read on warned steps too
    np.testing.assert_array_equal(rows["a.count"], np.arange(11))


# --- Strings, and events on every type ---------------------------------------------------------

def test_strings_are_recorded_quoted_connected_and_set_by_events(
        edges_fmus: dict[str, Path], tmp_path: Path) -> None:
    fmu = str(edges_fmus["variable"])
    text = 'hello, "world"'
    data = system(edges_fmus["variable"],
                  components={"a": {"fmu": fmu, "start": {"text_in": "first"}}, "b": {"fmu": fmu}},
                  connections=[{"from": "a.text", "to": "b.text_in"}],
                  events=[{"time": 0.3, "set": "a.text_in", "value": text}],
                  outputs={"signals": ["a.text", "b.text", "a.count"]})
    result = run_system(parse_system(data), tmp_path)
    rows = read_results(result.csv)[0]
    expected = np.where(rows["time"] > 0.3 + 1e-9, text, "first")
    assert list(rows["a.text"]) == list(expected)
    assert list(rows["b.text"]) == list(expected)  # Gauss–Seidel: b takes a's output of the step
    assert '"hello, ""world"""' in result.csv.read_text()  # quoted, the quotes doubled


def test_events_on_integer_boolean_enumeration_and_string_inputs(
        edges_fmus: dict[str, Path], tmp_path: Path) -> None:
    data = system(edges_fmus["variable"],
                  components={"a": {"fmu": str(edges_fmus["variable"]),
                                    "start": {"flag_in": "true", "gear_in": "mid"}}},
                  events=[{"time": 0.2, "set": "a.level_in", "value": 7},
                          {"time": 0.2, "set": "a.flag_in", "value": False},
                          {"time": 0.2, "set": "a.gear_in", "value": "high"},
                          {"time": 0.5, "set": "a.gear_in", "value": 1},
                          {"time": 0.6, "set": "a.text_in", "value": "six"},
                          {"time": 0.7, "set": "a.flag_in", "value": "true"}])
    rows = read_results(run_system(parse_system(data), tmp_path).csv)[0]
    t = rows["time"]
    after = lambda when: t > when + 1e-9  # noqa: E731 - an input set at `when` shows a step later
    np.testing.assert_array_equal(rows["a.level"], np.where(after(0.2), 7, 0))
    np.testing.assert_array_equal(rows["a.flag"], np.where(after(0.2) & ~after(0.7), 0, 1))
    np.testing.assert_array_equal(rows["a.gear"], np.where(after(0.5), 1,
                                                           np.where(after(0.2), 3, 2)))
    assert list(rows["a.text"]) == list(np.where(after(0.6), "six", "none"))


def test_string_set_on_the_command_line(edges_fmus: dict[str, Path], tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(f"[system]\nname = 's'\nstep = 0.1\nstop_time = 0.3\n"
                    f"[components.a]\nfmu = '{edges_fmus['variable']}'\n")
    done = _cli("run", str(path), "--out", str(tmp_path / "out"), "--no-plots",
                "--set", 'a.text_in="from the command line"', "--set", "a.tag=rig-7")
    assert done.returncode == 0, done.stderr
    rows = read_results(tmp_path / "out" / "s.csv")[0]
    assert set(rows["a.text"]) == {"from the command line"}
    record = json.loads((tmp_path / "out" / "run.json").read_text())
    assert record["overrides"] == {"a.text_in": "from the command line", "a.tag": "rig-7"}


# --- stop times between steps -----------------------------------------------------------------

def test_stop_time_between_steps_shortens_the_last_step(edges_fmus: dict[str, Path],
                                                        tmp_path: Path) -> None:
    result = run_system(parse_system(system(edges_fmus["variable"], stop=1.07)), tmp_path)
    rows = read_results(result.csv)[0]
    assert rows["time"][-1] == pytest.approx(1.07, abs=1e-12)
    np.testing.assert_allclose(rows["a.w"], rows["time"], atol=1e-12)  # w: the FMU's own time
    assert rows["a.count"][-1] == 11 and result.status == "ok"
    assert any("last step shortened to 0.07 s" in note for note in result.notes)


@pytest.mark.parametrize("stop, nearest", [(1.07, "1.1"), (1.03, "1")])
def test_stop_time_between_steps_is_refused_for_a_fixed_step_fmu(
        edges_fmus: dict[str, Path], stop: float, nearest: str) -> None:
    with pytest.raises(ConnectionCheckError) as caught:
        Simulation(parse_system(system(edges_fmus["fixed"], stop=stop)))
    message = str(caught.value)
    assert f"{stop:g} s is not a whole number of 0.1 s steps" in message
    assert "a cannot take a shorter last step" in message
    assert f"the nearest stop time it reaches is {nearest} s" in message


# --- unit conversion on connections -----------------------------------------------------------

def test_connections_convert_units_with_a_common_base(edges_fmus: dict[str, Path],
                                                      tmp_path: Path) -> None:
    fmu = str(edges_fmus["variable"])
    data = system(edges_fmus["variable"], components={"a": {"fmu": fmu}, "b": {"fmu": fmu}},
                  connections=[{"from": "a.w", "to": "b.w_in"},         # rad/s -> rpm
                               {"from": "a.temp", "to": "b.temp_in"}],  # degC -> K
                  outputs={"signals": ["a.w", "b.w_echo", "a.temp", "b.temp_echo"]})
    result = run_system(parse_system(data), tmp_path)
    rows = read_results(result.csv)[0]
    np.testing.assert_allclose(rows["b.w_echo"], rows["a.w"] * RPM_PER_RAD_S, rtol=1e-14)
    np.testing.assert_allclose(rows["b.temp_echo"], rows["a.temp"] + 273.15, rtol=1e-14)
    assert any("a.w -> b.w_in: rad/s -> rpm" in note for note in result.notes)
    notes = json.loads((tmp_path / "run.json").read_text())["notes"]
    assert any("a.temp -> b.temp_in: degC -> K, x 1 + 273.15" in note for note in notes)


def test_connection_between_different_base_units_is_refused(edges_fmus: dict[str, Path]) -> None:
    fmu = str(edges_fmus["variable"])
    data = system(edges_fmus["variable"], components={"a": {"fmu": fmu}, "b": {"fmu": fmu}},
                  connections=[{"from": "a.w", "to": "b.length_in"}])
    with pytest.raises(ConnectionCheckError) as caught:
        Simulation(parse_system(data))
    assert caught.value.problems == ["a.w -> b.length_in: unit rad/s does not match m"]


# --- values checked before the first step -----------------------------------------------------

BAD_VALUES = {  # (section, name, value): what the message says about it
    ("start", "level_in", 1.7): "1.7 is not a whole number (an Integer)",
    ("start", "flag_in", "yes"): '"yes" is not a Boolean (true or false)',
    ("start", "gear_in", "top"): '"top" is not one of the enumeration\'s items '
                                 "(low = 1, mid = 2, high = 3)",
    ("start", "text_in", True): "true is not a String",
    ("parameters", "limit", 11.0): "11.0 is above the maximum 10",
    ("parameters", "end_fraction", -1): "-1 is below the minimum 0",
    ("parameters", "end_count", "ten"): '"ten" is not a number (end_count is an Integer)',
    ("parameters", "w", 1.0): "w is an output, which cannot be set",
}


def test_every_bad_value_is_reported_at_once_before_the_run(edges_fmus: dict[str, Path],
                                                            tmp_path: Path) -> None:
    fmu = edges_fmus["variable"]
    lines = [f"[system]\nname = 'bad'\nstep = 0.1\nstop_time = 1\n[components.a]\nfmu = '{fmu}'"]
    for section in ("parameters", "start"):
        lines.append(f"[components.a.{section}]")
        lines += [f"{name} = {json.dumps(value) if not isinstance(value, bool) else 'true'}"
                  for (where, name, value) in BAD_VALUES if where == section]
    lines.append("[[events]]\ntime = 0.5\nset = 'a.w_in'\nvalue = 'fast'")
    path = tmp_path / "bad.toml"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ConnectionCheckError) as caught:
        Simulation(load_system(path))
    problems = caught.value.problems
    assert len(problems) == len(BAD_VALUES) + 1
    for (section, name, _), says in BAD_VALUES.items():
        assert f"{path}: components.a.{section}.{name}: {says}" in problems, (name, problems)
    assert f'{path}: event at 0.5 s setting a.w_in: "fast" is not a number (w_in is a Real)' \
        in problems
    assert not (tmp_path / "bad").exists()


def test_cli_reports_bad_set_values_and_plot_signals_before_running(
        edges_fmus: dict[str, Path], tmp_path: Path) -> None:
    path = tmp_path / "cli.toml"
    path.write_text(f"[system]\nname = 'cli'\nstep = 0.1\nstop_time = 1000000\n"
                    f"[components.a]\nfmu = '{edges_fmus['variable']}'\n")
    done = _cli("run", str(path), "--set", "a.level_in=1.7", "--set", "a.limit=true",
                "--set", "a.gear_in=top", "--plot", "a.nosuch", cwd=tmp_path)
    assert done.returncode == 1 and "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ccpp-cosim: error: 4 problems before the run")
    for part in ("--set a.level_in: 1.7 is not a whole number",
                 "--set a.limit: true is not a number (limit is a Real)",
                 '--set a.gear_in: "top" is not one of',
                 "--plot: a.nosuch: a has no variable 'nosuch'"):
        assert part in lines[0]
    assert not (tmp_path / "out").exists()  # nothing ran, no run folder was made


def test_nan_output_message_is_a_plain_number(native_fmu: Path, tmp_path: Path) -> None:
    data = {"system": {"name": "nan", "step": 0.01, "stop_time": 1.0},
            "components": {"native": {"fmu": str(native_fmu),
                                      "parameters": {"fail_time": 0.2, "fail_status": 5}}}}
    with pytest.raises(SimulationError) as caught:
        run_system(parse_system(data), tmp_path)
    assert str(caught.value) == "native.y at t = 0.21 s: output is nan"
    assert json.loads((tmp_path / "run.json").read_text())["status"] == "error"


def test_event_on_an_output_is_refused_in_plain_words(edges_fmus: dict[str, Path]) -> None:
    data = system(edges_fmus["variable"], events=[{"time": 0.1, "set": "a.count", "value": 1}])
    with pytest.raises(ConnectionCheckError) as caught:
        Simulation(parse_system(data))
    assert "event at 0.1 s: a.count is an output, which cannot be set" in caught.value.problems



def test_ssp_parameter_set_values_are_checked_naming_the_set(edges_fmus: dict[str, Path],
                                                            tmp_path: Path) -> None:
    ssv = tmp_path / "values.ssv"
    ssv.write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
        ' version="1.0" name="values"><ssv:Parameters>'
        '<ssv:Parameter name="limit"><ssv:Real value="11"/></ssv:Parameter>'
        '<ssv:Parameter name="gear_in"><ssv:Enumeration value="top"/></ssv:Parameter>'
        '</ssv:Parameters></ssv:ParameterSet>\n')
    ssd = tmp_path / "edges.ssd"
    ssd.write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"'
        ' version="1.0" name="edges"><ssd:System name="edges"><ssd:Elements>'
        f'<ssd:Component name="a" source="{edges_fmus["variable"].as_uri()}">'
        '<ssd:ParameterBindings><ssd:ParameterBinding source="values.ssv"/></ssd:ParameterBindings>'
        '</ssd:Component></ssd:Elements></ssd:System>'
        '<ssd:DefaultExperiment startTime="0" stopTime="1"/></ssd:SystemStructureDescription>\n')
    with pytest.raises(ConnectionCheckError) as caught:
        Simulation(load_system(ssd))
    where = f"{ssd}: values.ssv parameter"
    assert caught.value.problems == [
        f"{where} 'limit': 11.0 is above the maximum 10",
        f"{where} 'gear_in': \"top\" is not one of the enumeration's items "
        "(low = 1, mid = 2, high = 3)"]


def test_a_closed_rig_port_is_reported_as_closed_not_as_zero_errors() -> None:
    from ccpp_cosim.hw.emulator import FaultPlan
    from ccpp_cosim.hw.proxy import LinkError

    from test_hw_proxy import DT, driven_proxy, rig

    with rig(FaultPlan(vanish_after=10), watchdog_s=0.15) as emulator:
        proxy = driven_proxy(emulator.device, timeout=0.02, max_link_errors=2,
                             watchdog_timeout=0.15)
        with pytest.raises(LinkError) as caught:
            for k in range(100):
                proxy.step(k * DT, DT)
        emulator.wait_until_stopped(3.0)
    assert "read failed" in str(caught.value), str(caught.value)  # what happened to the port
    assert "timeouts 0, CRC errors 0" not in str(caught.value)


class Labeller(Model):
    """Test model: ``label`` [text] is ``prefix`` and the step count; ``heard`` echoes ``text``."""

    variables = (
        string("prefix", "parameter", "step", "label prefix"),
        string("text", "input", "", "a string in"),
        string("label", "output", "", "prefix and step count"),
        string("heard", "output", "", "text as received"),
    )

    def initialize(self, start_time: float) -> None:
        self.steps = 0
        self.label = f"{self.prefix} 0"

    def step(self, t: float, dt: float) -> None:
        self.steps += 1
        self.label = f"{self.prefix} {self.steps}"
        self.heard = self.text


def test_strings_between_in_process_models(tmp_path: Path) -> None:
    model = "test_master_edges:Labeller"
    data = {"system": {"name": "labels", "step": 0.1, "stop_time": 0.5},
            "components": {"a": {"model": model, "parameters": {"prefix": "a, said \"x\""}},
                           "b": {"model": model}},
            "connections": [{"from": "a.label", "to": "b.text"}],
            "outputs": {"signals": ["a.label", "b.heard"]}}
    rows = read_results(run_system(parse_system(data), tmp_path, mode="in-process").csv)[0]
    expected = [f'a, said "x" {k}' for k in range(6)]
    assert list(rows["a.label"]) == expected
    assert list(rows["b.heard"]) == [""] + expected[1:]  # Gauss–Seidel: a's label of the step


class Huge(Model):
    """Test model: two outputs at ``level`` [1] (1e308: finite, but their sum overflows), and
    ``bad`` [1] NaN from ``nan_at`` [s] on."""

    variables = (
        real("level", "parameter", 1e308, "1", "the outputs' value"),
        real("nan_at", "parameter", 1e9, "s", "when bad turns NaN"),
        real("x", "output", 0.0, "1", "level"),
        real("y", "output", 0.0, "1", "level"),
        real("bad", "output", 0.0, "1", "0, then NaN"),
    )

    def initialize(self, start_time: float) -> None:
        self.x = self.y = self.level

    def step(self, t: float, dt: float) -> None:
        self.x = self.y = self.level
        self.bad = math.nan if t + dt >= self.nan_at else 0.0


def test_finite_values_whose_sum_overflows_run_and_a_nan_is_still_found(tmp_path: Path) -> None:
    data = {"system": {"name": "huge", "step": 0.1, "stop_time": 0.5},
            "components": {"h": {"model": "test_master_edges:Huge"}},
            "outputs": {"signals": ["h.x", "h.y", "h.bad"]}}
    result = run_system(parse_system(data), tmp_path / "ok", mode="in-process")
    assert result.status == "ok" and result.steps == 5, result.message
    np.testing.assert_array_equal(read_results(result.csv)[0]["h.x"], [1e308] * 6)
    data["components"]["h"]["parameters"] = {"nan_at": 0.3}
    with pytest.raises(SimulationError, match="h.bad") as caught:
        run_system(parse_system(data), tmp_path / "nan", mode="in-process")
    assert "t = 0.3" in str(caught.value), caught.value
