"""The project's FMI runtime under abuse: every FMU through a native host with no Python of its
own, fmpy processes, odd resource paths. Each case family of each FMU runs in a process of its
own, so a crash or a hang is seen and named (the host prints each case and call as it goes).

The rules held everywhere: no signal, no hang, no fmi2Fatal; every refusal (Discard, Error, a
NULL instance) comes with a logged message, errors even with logging off; outputs after a step
that returned fmi2OK are finite. Where an outcome is decided by the model (a bad parameter or
input value), the FMU must decide as the same model class does stepped in this process.
"""

from __future__ import annotations

import concurrent.futures
import json
import shutil
import subprocess
import sys
import textwrap
import urllib.parse
from collections.abc import Callable
from pathlib import Path

import pytest

from ccpp_cosim.build import build_fmu, discover, fmu_source
from ccpp_cosim.export import interop
from ccpp_cosim.export.native_loader import find_compiler
from robustness import host as h

TESTS = Path(__file__).resolve().parent
LAG_WRAPPER = TESTS / "fmus" / "lag" / "ccpp_test_lag_fmu.py"
PROJECT = discover()
# Without its rig the hardware proxy refuses initialisation: only the calls before it apply.
NEEDS_RIG = {"hwproxy"}
STEP = 1e-3


@pytest.fixture(scope="module")
def script_host(tmp_path_factory) -> Path:
    if find_compiler() is None:
        pytest.skip("no C compiler for the native host")
    return interop.compile_c_host(h.HOST_SOURCE, tmp_path_factory.mktemp("host") / "fmi2_script")


@pytest.fixture(scope="module")
def unpacked(tmp_path_factory) -> dict[str, h.Unpacked]:
    root = tmp_path_factory.mktemp("runtime")
    fmus = {name: build_fmu(source, root / "fmus") for name, source in PROJECT.items()}
    fmus["lag"] = build_fmu(fmu_source(LAG_WRAPPER), root / "fmus")
    return {name: h.unpack(fmu, root / "unpacked" / name) for name, fmu in fmus.items()}


def model_class(name: str) -> type:
    return fmu_source(LAG_WRAPPER).model_class if name == "lag" else PROJECT[name].model_class


# --- what the model itself does with a value: the truth the FMU is held to ---------------------

_MODEL_CHILD = """
import json, sys
from ccpp_cosim.build import discover, fmu_source

def outcome(cls, name, value, as_input):
    model = cls()
    if not as_input:
        setattr(model, name, value)
    try:
        model.initialize(0.0)
        model.require_finite_outputs()
    except Exception:
        return False, False
    if as_input:
        setattr(model, name, value)
    try:
        model.require_step_within_bounds(STEP)
        model.step(0.0, STEP)
        model.require_finite_outputs()
    except Exception:
        return True, False
    return True, True

wrapper, cases = sys.argv[1], json.loads(sys.stdin.read())
cls = fmu_source(wrapper).model_class
print(json.dumps({case: outcome(cls, *args) for case, args in cases.items()}))
"""


def in_process_outcomes(name: str, cases: dict[str, tuple]) -> dict[str, tuple[bool, bool]]:
    """(initialisation accepted, first step accepted) per case, for the model class stepped in
    a process of its own, with the hosts' memory limit."""
    wrapper = LAG_WRAPPER if name == "lag" else PROJECT[name].script
    done = subprocess.run([sys.executable, "-c", f"STEP = {STEP!r}\n" + _MODEL_CHILD,
                           str(wrapper)], input=json.dumps(cases), capture_output=True,
                          text=True, timeout=300, check=True, preexec_fn=h.limit_memory)
    return {case: tuple(result) for case, result in json.loads(done.stdout).items()}


def _value(text: str, kind: str) -> float | int:
    return float(text) if kind == "Real" else int(text)


def value_cases(fmu: h.Unpacked, name: str) -> tuple[list[str], dict[str, tuple]]:
    """Every parameter and input at every bad value: script and expectations by case."""
    lines, cases = [fmu.library_line()], {}
    outputs = " ".join(str(v.vr) for v in fmu.of("output", "Real")) or None
    for var in fmu.variables:
        if var.causality not in ("parameter", "input") or var.type not in ("Real", "Integer"):
            continue
        setter = "setr" if var.type == "Real" else "seti"
        for text in (h.BAD_REALS if var.type == "Real" else h.BAD_INTEGERS):
            case = f"{var.name}={text}"
            as_input = var.causality == "input"
            lines += [f"case {case}", "inst 0 0 robust - - 1", "setup 0 0", "enter 0"]
            if not as_input:
                lines.append(f"{setter} 0 {var.vr} {text}")
            lines.append("exit 0")
            if as_input:
                lines.append(f"{setter} 0 {var.vr} {text}")
            lines.append(f"step 0 0 {STEP}")
            if outputs:
                lines.append(f"getr 0 {outputs}")
            lines.append("free 0")
            cases[case] = (var.name, _value(text, var.type), as_input)
    return lines, in_process_outcomes(name, cases)


def order_cases(fmu: h.Unpacked) -> tuple[list[str], dict[str, list[str]]]:
    """Calls out of the FMI 2.0 order and bad arguments: script and expected statuses (of the
    calls after ``inst``, in order; ``*`` for any)."""
    out = fmu.of("output", "Real")[0].vr
    inp = (fmu.of("input", "Real") or fmu.of("input"))[0]
    fixed = (fmu.of("parameter", "Real", "fixed") or fmu.of("parameter", None, "fixed"))[0]
    tunable = fmu.of("parameter", None, "tunable")
    setter = {"Real": "setr", "Integer": "seti", "Boolean": "setb"}
    init = h.initialised(0)
    cases: dict[str, tuple[list[str], list[str]]] = {
        "exit_without_enter": (["inst 0 0 a - - 1", "setup 0 0", "exit 0", "free 0"],
                               ["ok", "0", "3", "0"]),
        "step_before_initialisation": (["inst 0 0 a - - 1", "setup 0 0", f"step 0 0 {STEP}",
                                        "free 0"], ["ok", "0", "3", "0"]),
        "step_in_initialisation_mode": (["inst 0 0 a - - 1", "setup 0 0", "enter 0",
                                         f"step 0 0 {STEP}", "free 0"],
                                        ["ok", "0", "0", "3", "0"]),
        "enter_twice": (["inst 0 0 a - - 1", "setup 0 0", "enter 0", "enter 0", "free 0"],
                        ["ok", "0", "0", "3", "0"]),
        "setup_after_enter": (["inst 0 0 a - - 1", "setup 0 0", "enter 0", "setup 0 0",
                               "free 0"], ["ok", "0", "0", "3", "0"]),
        "get_before_initialisation": (["inst 0 0 a - - 1", f"getr 0 {out}", "free 0"],
                                      ["ok", "3", "0"]),
        "step_after_terminate": ([*init, f"step 0 0 {STEP}", "term 0", f"step 0 {STEP} {STEP}",
                                  "free 0"], ["ok", "0", "0", "0", "0", "0", "3", "0"]),
        "terminate_twice": ([*init, "term 0", "term 0", "free 0"],
                            ["ok", "0", "0", "0", "0", "3", "0"]),
        "set_output": ([*init, f"setr 0 {out} 1.0", "free 0"], ["ok", "0", "0", "0", "3", "0"]),
        "set_output_in_initialisation": (["inst 0 0 a - - 1", "setup 0 0", "enter 0",
                                          f"setr 0 {out} 1.0", "free 0"],
                                         ["ok", "0", "0", "3", "0"]),
        "set_fixed_parameter_after_initialisation": (
            [*init, f"{setter[fixed.type]} 0 {fixed.vr} 1", "free 0"],
            ["ok", "0", "0", "0", "3", "0"]),
        "wrong_guid": (["inst 0 0 a {00000000-0000-0000-0000-000000000000} - 1"], ["NULL"]),
        "null_guid": (["inst 0 0 a null - 1"], ["NULL"]),
        "remote_uri": (["inst 0 0 a - file://elsewhere/x 1"], ["NULL"]),
        "relative_uri": (["inst 0 0 a - resources 1"], ["NULL"]),
        "missing_resources": (["inst 0 0 a - file:///nonexistent/resources 1"], ["NULL"]),
        "bad_percent_encoding": ([f"inst 0 0 a - file://{fmu.folder}/resource%G1 1"], ["NULL"]),
        "null_uri_uses_the_fmus_own_resources": (
            ["inst 0 0 a - null 1", "setup 0 0", "enter 0", "exit 0", f"step 0 0 {STEP}",
             "free 0"], ["ok", "0", "0", "0", "0", "0"]),
        "step_zero": ([*init, "step 0 0 0", f"step 0 0 {STEP}", "free 0"],
                      ["ok", "0", "0", "0", "3", "0", "0"]),
        "step_negative": ([*init, f"step 0 0 -{STEP}", "free 0"], ["ok", "0", "0", "0", "3", "0"]),
        "step_nan": ([*init, "step 0 0 nan", "free 0"], ["ok", "0", "0", "0", "3", "0"]),
        "step_huge": ([*init, "step 0 0 1e6", "status 0", f"step 0 0 {STEP}", "term 0",
                       "free 0"], ["ok", "0", "0", "0", "2", "0", "3", "0", "0"]),
        "unknown_value_reference": ([*init, "getr 0 99999", "free 0"],
                                    ["ok", "0", "0", "0", "3", "0"]),
        "wrong_type_value_reference": ([*init, f"geti 0 {out}", "free 0"],
                                       ["ok", "0", "0", "0", "3", "0"]),
        "unsupported_functions": ([*init, "unsupported 0", "free 0"],
                                  ["ok", "0", "0", "0", "3", "3", "0"]),
        "unknown_log_category": (["inst 0 0 a - - 1", "logging 0 1 logStatusError",
                                  "logging 0 1 noSuchCategory", "free 0"],
                                 ["ok", "0", "3", "0"]),
        "pointer_never_instantiated": (["bogus 0", "freenull 0"], ["3", "0", "0"]),
        "reset_gives_a_fresh_instance": (
            [*h.initialised(1, name="fresh"), f"getr 1 {out}", *init,
             f"{setter[inp.type]} 0 {inp.vr} 1", *[f"step 0 {k * STEP} {STEP}" for k in range(5)],
             "reset 0", "setup 0 0", "enter 0", "exit 0", f"getr 0 {out}", "free 0", "free 1"],
            ["*"] * 22),
    }
    if tunable:
        var = tunable[0]
        cases["set_tunable_parameter_after_initialisation"] = (
            [*init, f"{setter[var.type]} 0 {var.vr} 0", "free 0"],
            ["ok", "0", "0", "0", "*", "0"])
    lines, expected = [fmu.library_line()], {}
    for case, (body, statuses) in cases.items():
        lines += [f"case {case}", *body]
        expected[case] = statuses
    # the logging-off variant of a refusal: errors are logged anyway
    lines += ["case error_logged_with_logging_off", "inst 0 0 quiet - - 0", "setup 0 0",
              "exit 0", "free 0"]
    expected["error_logged_with_logging_off"] = ["ok", "0", "3", "0"]
    return lines, expected


def init_refusal_cases(fmu: h.Unpacked) -> tuple[list[str], dict[str, list[str]]]:
    """For the hardware proxy without its rig: initialisation refused, cleanly, again and again."""
    lines = [fmu.library_line()]
    for k in range(10):
        lines += [f"case refused_{k}", f"inst 0 0 proxy{k} - - {k % 2}", "setup 0 0", "enter 0",
                  "exit 0", f"step 0 0 {STEP}", "reset 0", "free 0"]
    return lines, {f"refused_{k}": ["ok", "0", "0", "3", "3", "*", "0"] for k in range(10)}


# --- the runs: every family of every FMU, two processes at a time ---------------------------------

def run_families(host: Path, unpacked: dict[str, h.Unpacked], order: Callable | None = None
                 ) -> dict[tuple[str, str], tuple[h.Run, dict]]:
    """Every case family of every FMU through ``host``, two processes at a time; ``order``:
    the out-of-order cases' builder (:func:`order_cases`, FMI 3.0 has its own)."""
    order = order or order_cases
    jobs = {}
    for name, fmu in unpacked.items():
        if name == "lag":
            continue
        jobs[(name, "values")] = lambda fmu=fmu, name=name: value_cases(fmu, name)
        jobs[(name, "order")] = (lambda fmu=fmu: init_refusal_cases(fmu)) if name in NEEDS_RIG \
            else (lambda fmu=fmu: order(fmu))
    cycle_fmus = [n for n in unpacked if n not in NEEDS_RIG]
    jobs[("all", "cycles")] = lambda: (
        [*(unpacked[n].library_line(k) for k, n in enumerate(cycle_fmus)),
         *(f"case cycles_{n}\ncycles {k} 300" for k, n in enumerate(cycle_fmus))], {})

    def run(job):
        lines, expected = job()
        return h.run(host, lines, 300.0), expected

    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        futures = {key: pool.submit(run, job) for key, job in jobs.items()}
        return {key: future.result() for key, future in futures.items()}


@pytest.fixture(scope="module")
def runs(script_host, unpacked) -> dict[tuple[str, str], tuple[h.Run, dict]]:
    return run_families(script_host, unpacked)


def _assert_clean(run: h.Run, what: str) -> None:
    assert not run.crashed and run.returncode == 0, (
        f"{what}: {run.describe()} during case {list(run.cases)[-1] if run.cases else '?'}\n"
        + run.output[-3000:])
    assert "end" in run.cases, f"{what}: the script did not finish\n{run.output[-2000:]}"
    fatal = [(case.name, call) for case in run.cases.values() for call in case.calls
             if call.status == "4"]
    assert fatal == [], f"{what}: fmi2Fatal returned"


@pytest.mark.parametrize("name", sorted(PROJECT))
def test_bad_values_never_crash_and_match_the_model(runs, name):
    run, expected = runs[(name, "values")]
    _assert_clean(run, f"{name} values")
    mismatches, silent, non_finite = [], [], []
    for case, (init_ok, step_ok) in expected.items():
        calls = {call.command: call for call in run.cases[case].calls}
        silent += [(case, c.command) for c in h.refusals_without_message(run.cases[case])]
        exit_ok = calls["exit"].status == "0"
        stepped = calls["step"].status == "0"
        if (exit_ok, stepped) != (init_ok, step_ok):
            mismatches.append((case, calls["exit"].status, calls["step"].status,
                               init_ok, step_ok))
        if stepped and "getr" in calls and not h.finite(calls["getr"].values):
            non_finite.append((case, calls["getr"].values))
    assert silent == [], f"refusals without a message: {silent[:10]}"
    assert non_finite == [], f"fmi2OK steps with non-finite outputs: {non_finite[:5]}"
    assert mismatches == [], ("FMU and in-process model disagree (case, exit, step, model "
                              f"init ok, model step ok): {mismatches[:10]}")
    assert len(expected) >= 5  # every FMU has parameters or inputs to abuse


@pytest.mark.parametrize("name", sorted(PROJECT))
def test_calls_out_of_order_are_refused_with_a_message(runs, name):
    run, expected = runs[(name, "order")]
    _assert_clean(run, f"{name} order")
    wrong = []
    for case, statuses in expected.items():
        got = [call.status for call in run.cases[case].calls]
        if len(got) != len(statuses) or any(e not in ("*", g) for e, g in zip(statuses, got)):
            wrong.append((case, got, statuses))
        threshold = 3 if case == "error_logged_with_logging_off" else 2
        silent = h.refusals_without_message(run.cases[case], threshold)
        if silent:
            wrong.append((case, "silent", [c.command for c in silent]))
    assert wrong == []


def logged(run: h.Run, case: str) -> str:
    """Every message logged during a case, joined."""
    return " | ".join(text for call in run.cases[case].calls for _, _, text in call.logs)


@pytest.mark.parametrize("name", sorted(set(PROJECT) - NEEDS_RIG))
def test_messages_name_the_problem(runs, name):
    run, _ = runs[(name, "order")]
    assert "max_communication_step" in logged(run, "step_huge")
    assert "fmi2ExitInitializationMode" in logged(run, "exit_without_enter")
    assert "GUID" in logged(run, "wrong_guid")
    assert "output" in logged(run, "set_output")
    assert "after initialisation" in logged(run, "set_fixed_parameter_after_initialisation")
    assert "status" in run.cases["step_huge"].calls[5].command
    terminated = run.cases["step_huge"].calls[5].values
    assert terminated[:2] == ["1", "0"]  # no rollback: after a refused step the slave asks to end


@pytest.mark.parametrize("name", sorted(set(PROJECT) - NEEDS_RIG))
def test_reset_returns_a_fresh_instances_values(runs, name):
    run, _ = runs[(name, "order")]
    reads = [call.values for call in run.cases["reset_gives_a_fresh_instance"].calls
             if call.command == "getr"]
    assert len(reads) == 2 and reads[0] == reads[1]


def test_instantiate_free_cycles(runs):
    run, _ = runs[("all", "cycles")]
    _assert_clean(run, "cycles")
    for case in run.cases.values():
        if case.name.startswith("cycles_"):
            assert case.calls[-1].status == "300", (case.name, case.calls[-1])


# --- several FMUs and instances in one native process -----------------------------------------

EXCITATION = {"bldc": {"v_ref": 5.0}, "propeller": {"omega": 60.0, "collective": 10.0},
              "linkage": {"collective_cmd": 5.0}, "controller": {"speed_setpoint_rpm": 1000.0},
              "vehicle": {"z_ref": 1.0}, "lag": {"u": 1.0}}


def _in_process_outputs(name: str, inputs: dict[str, float], steps: int) -> list[float]:
    cls = model_class(name)
    model = cls()
    model.initialize(0.0)
    for key, value in inputs.items():
        setattr(model, key, value)
    for k in range(steps):
        model.step(k * STEP, STEP)
    return [float(getattr(model, v.name)) for v in cls.variables
            if v.causality == "output" and v.type == "Real"]


def test_different_fmus_and_instances_in_one_native_process(script_host, unpacked):
    names = sorted(set(unpacked) - NEEDS_RIG)
    steps = 20
    lines = [unpacked[n].library_line(k) for k, n in enumerate(names)]
    for k, name in enumerate(names):  # two instances of each, the second at other inputs
        lines += [*h.initialised(2 * k, k, name=f"{name}A"),
                  *h.initialised(2 * k + 1, k, name=f"{name}B")]
        for var, value in EXCITATION[name].items():
            vr = next(v.vr for v in unpacked[name].variables if v.name == var)
            lines.append(f"setr {2 * k} {vr} {value}")
    for step in range(steps):  # interleaved: every instance of every FMU at every step
        lines += [f"step {j} {step * STEP} {STEP}" for j in range(2 * len(names))]
    lines.append("case outputs")
    for k, name in enumerate(names):
        vrs = " ".join(str(v.vr) for v in unpacked[name].of("output", "Real"))
        lines += [f"getr {2 * k} {vrs}", f"getr {2 * k + 1} {vrs}"]
    lines += [f"free {j}" for j in range(2 * len(names))]
    run = h.run(script_host, lines, 300.0)
    _assert_clean(run, "several FMUs")
    reads = [c.values for c in run.cases["outputs"].calls]
    for k, name in enumerate(names):
        excited = _in_process_outputs(name, EXCITATION[name], steps)
        at_rest = _in_process_outputs(name, {}, steps)
        assert [float(v) for v in reads[2 * k]] == pytest.approx(excited, rel=1e-12, abs=1e-12)
        assert [float(v) for v in reads[2 * k + 1]] == pytest.approx(at_rest, rel=1e-12,
                                                                      abs=1e-12)


# --- resource paths: percent-encoding, UTF-8, any locale ----------------------------------------

ODD_FOLDER = "ünï cødé %41 #1"


def test_percent_encoded_and_utf8_resource_paths(script_host, unpacked, tmp_path):
    odd = tmp_path / ODD_FOLDER / "lag"
    shutil.copytree(unpacked["lag"].folder, odd)
    resources = odd / "resources"
    encoded = resources.as_uri()  # file:///...%C3%BC... as fmpy and most hosts build it
    raw = "file://" + str(resources)
    assert "%C3%BC" in encoded and "%2541" in encoded and "%23" in encoded
    forms = {"encoded": encoded, "localhost": encoded.replace("file://", "file://localhost"),
             "single_slash": encoded.replace("file:///", "file:/"),
             "raw_utf8": raw.replace(" ", "%20").replace("#", "%23").replace("%41", "%2541")}
    fmu = h.Unpacked(odd, unpacked["lag"].identifier, unpacked["lag"].guid, ())
    lines = [fmu.library_line()]
    for form, uri in forms.items():
        lines += [f"case {form}", f"inst 0 0 a - {uri} 1", "setup 0 0", "enter 0", "exit 0",
                  f"step 0 0 {STEP}", "free 0"]
    env = interop.clean_environment(LC_ALL="C", LANG="C")
    run = h.run(script_host, lines, 120.0, env=env)
    _assert_clean(run, "odd paths")
    for form in forms:
        assert [c.status for c in run.cases[form].calls] == ["ok", "0", "0", "0", "0", "0"], (
            form, run.cases[form].calls)
    assert urllib.parse.unquote(encoded).endswith(f"{ODD_FOLDER}/lag/resources")


# --- fmpy processes -----------------------------------------------------------------------------

_FMPY_CHILD = textwrap.dedent("""
    import sys
    if sys.argv[1] == "without":  # as on a machine without ccpp-cosim installed
        # the checkout's own folders, not a virtual environment kept inside the checkout
        sys.path[:] = [p for p in sys.path
                       if not p.startswith({repo!r}) or p.startswith(sys.prefix)]
        sys.meta_path[:] = [f for f in sys.meta_path if "__editable__" not in repr(f)]
    from fmpy import simulate_fmu
    for fmu in sys.argv[2:]:
        result = simulate_fmu(fmu, stop_time=0.01, output_interval=1e-3)
        print(fmu, float(result[result.dtype.names[1]][-1]))
    try:
        import ccpp_cosim
        print("ccpp_cosim from", ccpp_cosim.__file__)
    except ImportError:
        print("no ccpp_cosim")
""")


def _fmpy_process(mode: str, fmus: list[Path], cwd: Path) -> subprocess.CompletedProcess:
    code = _FMPY_CHILD.format(repo=str(TESTS.parent))
    return subprocess.run([sys.executable, "-c", code, mode, *map(str, fmus)], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("mode", ["with", "without"])
def test_different_fmus_one_after_another_in_one_fmpy_process(unpacked, tmp_path, mode):
    """The FMUs' own copies of ccpp_cosim, never the installed one nor each other's."""
    folder = next(iter(unpacked.values())).folder.parents[1] / "fmus"
    fmus = [folder / f"{unpacked[n].identifier}.fmu" for n in ("linkage", "controller",
                                                                "propeller", "lag")]
    done = _fmpy_process(mode, fmus, tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.count(".fmu ") == len(fmus)
    if mode == "without":
        assert "no ccpp_cosim" in done.stdout
    else:
        assert f"ccpp_cosim from {TESTS.parent}" in done.stdout


def test_ten_fmpy_processes_load_run_and_exit_cleanly(unpacked, tmp_path):
    folder = next(iter(unpacked.values())).folder.parents[1] / "fmus"
    fmus = [folder / f"{unpacked[n].identifier}.fmu" for n in ("bldc", "propeller")]
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        results = list(pool.map(lambda _: _fmpy_process("with", fmus, tmp_path), range(10)))
    codes = [r.returncode for r in results]
    assert codes == [0] * 10, [r.stderr[-500:] for r in results if r.returncode]


# --- what an FMU needs on another machine --------------------------------------------------------

def test_requirements_name_the_installed_versions_of_what_the_code_imports(unpacked):
    from importlib import metadata

    text = (unpacked["bldc"].folder / "resources" / "requirements.txt").read_text()
    pins = dict(line.split("==") for line in text.splitlines() if "==" in line)
    assert pins["numpy"] == metadata.version("numpy")
    assert pins["numba"] == metadata.version("numba")
    assert "pythonfmu" not in pins and "ccpp-cosim" not in pins  # bundled in the FMU
    serial = (unpacked["hwproxy"].folder / "resources" / "requirements.txt").read_text()
    assert f"pyserial=={metadata.version('pyserial')}" in serial


def test_a_missing_module_is_one_line_with_the_install_command(script_host, unpacked, tmp_path):
    broken = tmp_path / "lag"
    shutil.copytree(unpacked["lag"].folder, broken)
    blocks = broken / "resources" / "ccpp_cosim" / "blocks.py"
    blocks.write_text(blocks.read_text() + "\nimport no_such_package_xyz\n")
    fmu = h.Unpacked(broken, unpacked["lag"].identifier, unpacked["lag"].guid, ())
    run = h.run(script_host, [fmu.library_line(), "case missing", "inst 0 0 a - - 0"], 120.0)
    _assert_clean(run, "missing module")
    call = run.cases["missing"].calls[0]
    assert call.status == "NULL"
    assert len(call.logs) == 1
    text = call.logs[0][2]
    assert "'no_such_package_xyz'" in text and "pip install -r" in text
    assert str(broken / "resources" / "requirements.txt") in text
