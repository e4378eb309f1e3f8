"""The project's FMI 3.0 runtime under abuse, held to the FMI 2.0 runtime's rules
(tests/test_fmi_runtime.py): every FMI 3.0 build through a native host with no Python of its own
(tests/c_host/fmi3_script.c, which answers the FMI 2.0 host's scripts with FMI 3.0 calls), each
case family of each FMU in a process of its own, so that a crash or a hang is seen and named.

No signal, no hang, no fmi3Fatal; every refusal with a logged message (errors even with logging
off); finite outputs after every fmi3OK step; where a bad value's outcome is the model's to
decide, the same outcome as the model class stepped in its own process; and the FMI 3.0 build
gives the FMI 2.0 build's results, digit for digit, in the same native host.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("pythonfmu3", reason="pythonfmu3 not installed (pip install pythonfmu3==0.3.4)")

import test_fmi_runtime as fmi2  # noqa: E402  (the FMI 2.0 suite's scripts and truths)
from ccpp_cosim.build import build_fmu  # noqa: E402
from ccpp_cosim.export import interop  # noqa: E402
from ccpp_cosim.export.native_loader import find_compiler  # noqa: E402
from ccpp_cosim.master.resolve import built_fmu  # noqa: E402
from robustness import fmi3  # noqa: E402
from robustness import host as h  # noqa: E402

SOURCES = {**fmi2.PROJECT, "lag": fmi2.fmu_source(fmi2.LAG_WRAPPER)}
NEEDS_RIG = fmi2.NEEDS_RIG
STEP = fmi2.STEP


@pytest.fixture(scope="module")
def hosts(tmp_path_factory) -> dict[str, Path]:
    if find_compiler() is None:
        pytest.skip("no C compiler for the native host")
    folder = tmp_path_factory.mktemp("hosts")
    return {"3.0": interop.compile_c_host(fmi3.HOST_SOURCE, folder / "fmi3_script"),
            "2.0": interop.compile_c_host(h.HOST_SOURCE, folder / "fmi2_script")}


@pytest.fixture(scope="module")
def unpacked(tmp_path_factory) -> dict[str, h.Unpacked]:
    root = tmp_path_factory.mktemp("fmi3_runtime")
    return {name: fmi3.unpack(fmi3.built_fmi3(source), root / name)
            for name, source in SOURCES.items()}


def _without_case(lines: list[str], expected: dict, name: str) -> list[str]:
    """The script without case ``name``'s lines."""
    kept, skipping = [], False
    for line in lines:
        if line.startswith("case "):
            skipping = line == f"case {name}"
        if not skipping:
            kept.append(line)
    expected.pop(name)
    return kept


def order_cases(fmu: h.Unpacked) -> tuple[list[str], dict[str, list[str]]]:
    """The FMI 2.0 suite's calls out of order (but fmi2SetupExperiment's, which FMI 3.0 does not
    have: the host's ``setup`` only keeps the start time), and FMI 3.0's own refusals."""
    lines, expected = fmi2.order_cases(fmu)
    lines = _without_case(lines, expected, "setup_after_enter")
    out = fmu.of("output", "Real")[0].vr
    resources = fmu.folder / "resources"
    extra = {
        "values_for_one_reference": ([*h.initialised(0), f"count 0 {out}", "free 0"],
                                     ["ok", "0", "0", "0", "3", "3", "0"]),
        "model_exchange": (["me 0"], ["NULL"]),
        "event_mode": (["eventmode 0"], ["NULL"]),
        "uri_for_a_path": ([f"inst 0 0 a - {resources.as_uri()} 1"], ["NULL"]),
        "path_without_trailing_slash": (
            [f"inst 0 0 a - {resources} 1", "setup 0 0", "enter 0", "exit 0", f"step 0 0 {STEP}",
             "free 0"], ["ok", "0", "0", "0", "0", "0"]),
    }
    for case, (body, statuses) in extra.items():
        lines += [f"case {case}", *body]
        expected[case] = statuses
    return lines, expected


@pytest.fixture(scope="module")
def runs(hosts, unpacked) -> dict[tuple[str, str], tuple[h.Run, dict]]:
    return fmi2.run_families(hosts["3.0"], unpacked, order_cases)


@pytest.mark.parametrize("name", sorted(fmi2.PROJECT))
def test_bad_values_never_crash_and_match_the_model(runs, name):
    fmi2.test_bad_values_never_crash_and_match_the_model(runs, name)


@pytest.mark.parametrize("name", sorted(fmi2.PROJECT))
def test_calls_out_of_order_are_refused_with_a_message(runs, name):
    fmi2.test_calls_out_of_order_are_refused_with_a_message(runs, name)


# what each refusal's message must name, by case
MESSAGES = {"step_huge": "max_communication_step", "wrong_guid": "instantiationToken",
            "exit_without_enter": "fmi3ExitInitializationMode", "set_output": "output",
            "set_fixed_parameter_after_initialisation": "after initialisation",
            "values_for_one_reference": "scalars", "model_exchange": "co-simulation FMU only",
            "event_mode": "event mode", "uri_for_a_path": "is a URI"}


@pytest.mark.parametrize("name", sorted(set(fmi2.PROJECT) - NEEDS_RIG))
def test_messages_name_the_problem(runs, name):
    run, _ = runs[(name, "order")]
    unnamed = {case: fmi2.logged(run, case) for case, text in MESSAGES.items()
               if text not in fmi2.logged(run, case)}
    assert unnamed == {}
    # the refused step answered terminateSimulation (no rollback), at the time reached
    assert run.cases["step_huge"].calls[5].values == ["1", "0", "0"]


@pytest.mark.parametrize("name", sorted(set(fmi2.PROJECT) - NEEDS_RIG))
def test_reset_returns_a_fresh_instances_values(runs, name):
    fmi2.test_reset_returns_a_fresh_instances_values(runs, name)


def test_instantiate_free_cycles(runs):
    fmi2.test_instantiate_free_cycles(runs)


# --- several FMUs and instances in one native process, against the FMI 2.0 builds ------------

def _interleaved_script(fmus: dict[str, h.Unpacked], steps: int) -> list[str]:
    """Two instances of each FMU, the first excited, stepped in turn; then their outputs."""
    names = sorted(fmus)
    lines = [fmus[n].library_line(k) for k, n in enumerate(names)]
    for k, name in enumerate(names):
        lines += [*h.initialised(2 * k, k, name=f"{name}A"),
                  *h.initialised(2 * k + 1, k, name=f"{name}B")]
        for var, value in fmi2.EXCITATION[name].items():
            vr = next(v.vr for v in fmus[name].variables if v.name == var)
            lines.append(f"setr {2 * k} {vr} {value}")
    for step in range(steps):
        lines += [f"step {j} {step * STEP} {STEP}" for j in range(2 * len(names))]
    lines.append("case outputs")
    for k, name in enumerate(names):
        vrs = " ".join(str(v.vr) for v in fmus[name].of("output", "Real"))
        lines += [f"getr {2 * k} {vrs}", f"getr {2 * k + 1} {vrs}"]
    return lines + [f"free {j}" for j in range(2 * len(names))]


def test_different_fmus_and_instances_in_one_native_process_as_the_fmi2_builds(
        hosts, unpacked, tmp_path):
    names = sorted(set(unpacked) - NEEDS_RIG)
    fmi3_fmus = {n: unpacked[n] for n in names}
    fmi2_fmus = {n: h.unpack(built_fmu(SOURCES[n]), tmp_path / n) for n in names}
    reads = {}
    for version, fmus in (("3.0", fmi3_fmus), ("2.0", fmi2_fmus)):
        run = h.run(hosts[version], _interleaved_script(fmus, 20), 300.0)
        fmi2._assert_clean(run, f"FMI {version}, several FMUs")
        reads[version] = [c.values for c in run.cases["outputs"].calls if c.command == "getr"]
    assert len(reads["3.0"]) == 2 * len(names)
    assert reads["3.0"] == reads["2.0"]  # the same model code: the same digits
    for k, name in enumerate(names):  # and moved by the excitation, so the comparison says much
        assert reads["3.0"][2 * k] != reads["3.0"][2 * k + 1], name


def test_utf8_resource_path_under_the_c_locale(hosts, unpacked, tmp_path):
    odd = tmp_path / fmi2.ODD_FOLDER / "lag"
    shutil.copytree(unpacked["lag"].folder, odd)
    resources = odd / "resources"
    fmu = h.Unpacked(odd, unpacked["lag"].identifier, unpacked["lag"].guid, ())
    # the host percent-decodes its arguments (a space is %20); the runtime gets raw UTF-8
    quoted = str(resources).replace("%", "%25").replace(" ", "%20") + "/"
    lines = [fmu.library_line(), "case utf8", f"inst 0 0 a - {quoted} 1", "setup 0 0",
             "enter 0", "exit 0", f"step 0 0 {STEP}", "free 0", "case own",
             "inst 0 0 b - null 1", "setup 0 0", "enter 0", "exit 0", f"step 0 0 {STEP}",
             "free 0"]
    run = h.run(hosts["3.0"], lines, 120.0, env=interop.clean_environment(LC_ALL="C", LANG="C"))
    fmi2._assert_clean(run, "UTF-8 path")
    for case in ("utf8", "own"):
        assert [c.status for c in run.cases[case].calls] == ["ok", "0", "0", "0", "0", "0"], (
            case, run.cases[case].calls)


# --- exit: ordinary with the project's runtime, os._exit only past a foreign FMU binary ------

_EXIT_CHILD = """
import atexit, sys
from fmpy import simulate_fmu
from ccpp_cosim.master.components import exit_process
atexit.register(lambda: print("exit handlers ran", flush=True))
simulate_fmu(sys.argv[1], stop_time=0.01, output_interval=1e-3)
exit_process(0, force=True)
"""


def test_exit_process_ends_the_ordinary_way_unless_a_foreign_fmu_binary_was_loaded(tmp_path):
    lag = SOURCES["lag"]
    fmus = {"fmi3": fmi3.built_fmi3(lag), "fmi2": built_fmu(lag),
            "pythonfmu": build_fmu(lag, tmp_path, runtime="pythonfmu")}
    ordinary = {}
    for kind, fmu in fmus.items():
        done = subprocess.run([sys.executable, "-c", _EXIT_CHILD, str(fmu)], cwd=tmp_path,
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, (kind, done.stderr[-2000:])
        ordinary[kind] = "exit handlers ran" in done.stdout
    assert ordinary == {"fmi3": True, "fmi2": True, "pythonfmu": False}
