"""Every bad input a user can give ``ccpp-cosim`` that we tried, and the message it gets.

Runs each case through the real command in a scratch folder and writes the table to
docs/bad-inputs.md (paths shown relative to the scratch folder). The native test FMUs of
tests/native/ are compiled with gcc for the cases that need an FMU's types, ranges or units.
Usage: python scripts/bad_inputs_table.py
"""

from __future__ import annotations

import signal
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import fmpy

ROOT = Path(__file__).resolve().parents[1]
TABLE = ROOT / "docs" / "bad-inputs.md"
LAG_WRAPPER = ROOT / "tests" / "fmus" / "lag" / "ccpp_test_lag_fmu.py"


def native(folder: Path, source: Path, description: Path, name: str) -> Path:
    library = folder / f"{name}.so"
    subprocess.run(["gcc", "-shared", "-fPIC", "-O1", "-I", str(Path(fmpy.__file__).parent / "c-code"),
                    "-o", str(library), str(source), "-lm"], check=True)
    fmu = folder / f"{name}.fmu"
    with zipfile.ZipFile(fmu, "w") as archive:
        archive.write(description, "modelDescription.xml")
        archive.write(library, f"binaries/linux64/{name}.so")
    return fmu


def files(folder: Path) -> None:
    """The system files the cases use."""
    edges = native(folder, ROOT / "tests/native/edges/native_edges.c",
                   ROOT / "tests/native/edges/modelDescription.xml", "native_edges")
    counter = native(folder, ROOT / "tests/native/native_counter.c",
                     ROOT / "tests/native/modelDescription.xml", "native_counter")
    header = "[system]\nname = '{name}'\nstep = 0.1\nstop_time = 1\n"
    texts = {
        "edges": f"[components.a]\nfmu = '{edges}'\n[components.b]\nfmu = '{edges}'\n",
        "units": f"[components.a]\nfmu = '{edges}'\n[components.b]\nfmu = '{edges}'\n"
                 "[[connections]]\nfrom = 'a.w'\nto = 'b.length_in'\n",
        "causality": f"[components.a]\nfmu = '{edges}'\n[components.b]\nfmu = '{edges}'\n"
                     "[[connections]]\nfrom = 'a.w'\nto = 'b.w_echo'\n"
                     "[[connections]]\nfrom = 'a.w_in'\nto = 'b.w_in'\n",
        "types": f"[components.a]\nfmu = '{edges}'\n[components.b]\nfmu = '{edges}'\n"
                 "[[connections]]\nfrom = 'a.count'\nto = 'b.w_in'\n",
        "event_value": f"[components.a]\nfmu = '{edges}'\n"
                       "[[events]]\ntime = 0.5\nset = 'a.w_in'\nvalue = 'ten'\n",
        "event_output": f"[components.a]\nfmu = '{edges}'\n"
                        "[[events]]\ntime = 0.5\nset = 'a.count'\nvalue = 3\n",
        "fault": f"[components.native]\nfmu = '{counter}'\n"
                 "parameters = { fail_time = 0.5, fail_status = 3 }\n",
        "nan": f"[components.native]\nfmu = '{counter}'\n"
               "parameters = { fail_time = 0.5, fail_status = 5 }\n",
        "ends": f"[components.a]\nfmu = '{edges}'\nparameters = {{ end_count = 4 }}\n",
        "lag": f"[components.lag]\nfmu = '{LAG_WRAPPER}'\nstart = {{ u = 1.0 }}\n",
        "unknown_key": f"[components.a]\nfmu = '{edges}'\nparamters = {{ limit = 1 }}\n",
    }
    for name, text in texts.items():
        (folder / f"{name}.toml").write_text(header.format(name=name) + text)
    (folder / "slow.toml").write_text(header.format(name="slow").replace("stop_time = 1",
                                                                         "stop_time = 1e6")
                                      + f"[components.lag]\nfmu = '{LAG_WRAPPER}'\n")
    (folder / "syntax.toml").write_text("[system\nstep = 0.1\n")
    (folder / "a-file").write_text("")
    (folder / "a-folder").mkdir()
    (folder / "x.csv").write_text("time [s],x\n0,1\n1,2\n")
    (folder / "y.csv").write_text("time [s],y\n0,1\n1,2\n")
    (folder / "sweep.toml").write_text('[sweep]\nname = "s"\nsystem = "lag.toml"\n'
                                       '[parameters]\n"lag.T" = [0.1, 0.2]\n'
                                       '[figures]\ny = { signal = "lag.y", kind = "final" }\n')


CASES: list[tuple[str, list[str]]] = [
    ("`--out` under a file", ["run", "lag.toml", "--out", "a-file/run"]),
    ("`--out` that is a file", ["run", "lag.toml", "--out", "a-file"]),
    ("`--out` holding an earlier run", ["run", "lag.toml", "--out", "earlier", "--no-plots"]),
    ("`export-ssp --out` under a file", ["export-ssp", "lag.toml", "--out", "a-file/x.ssp"]),
    ("`export-ssp --out` not an .ssp", ["export-ssp", "lag.toml", "--out", "a-folder"]),
    ("`build --out` that is a file", ["build", "--out", "a-file"]),
    ("`sweep --out` under a file", ["sweep", "sweep.toml", "--out", "a-file/sweep"]),
    ("`--set` without a component", ["run", "--set", "x=fast"]),
    ("`--set` of a component the system lacks", ["run", "--set", "nosuch.x=1"]),
    ("`--set` of an event the system lacks",
     ["run", "--set", "controller.speed_setpoint_rpm@5=600"]),
    ("`--set system.step` not positive", ["run", "--set", "system.step=-1"]),
    ("`--set` a fraction for an Integer", ["run", "--set", "bldc.mode=1.7"]),
    ("`--set` a Boolean for a Real", ["run", "--set", "bldc.R=true"]),
    ("`--set` a parameter the FMU lacks", ["run", "--set", "bldc.nosuch=1"]),
    ("`--set` text for an Enumeration", ["run", "edges.toml", "--set", "a.gear_in=top"]),
    ("`--set` above a variable's maximum", ["run", "edges.toml", "--set", "a.limit=11"]),
    ("`--set` a Boolean as text", ["run", "edges.toml", "--set", "a.flag_in=yes"]),
    ("`--set` an output", ["run", "edges.toml", "--set", "a.w=1"]),
    ("several bad values at once", ["run", "edges.toml", "--set", "a.level_in=1.7", "--set",
                                    "a.end_fraction=-1", "--set", "b.text_in=true"]),
    ("`--plot` of a signal the system lacks", ["run", "edges.toml", "--plot", "a.nosuch"]),
    ("`--plot` of a String", ["run", "edges.toml", "--plot", "a.text"]),
    ("event value of the wrong type", ["run", "event_value.toml"]),
    ("event on an output", ["run", "event_output.toml"]),
    ("connection across base units", ["run", "units.toml"]),
    ("connection of the wrong causality", ["run", "causality.toml"]),
    ("connection of different types", ["run", "types.toml"]),
    ("stop time between steps, fixed-step FMUs", ["run", "lag.toml", "--stop-time", "1.05"]),
    ("system file syntax", ["run", "syntax.toml"]),
    ("system file unknown key", ["run", "unknown_key.toml"]),
    ("system file that does not exist", ["run", "nofile.toml"]),
    ("FMU fault in a step", ["run", "fault.toml", "--out", "fault", "--no-plots"]),
    ("NaN output", ["run", "nan.toml", "--out", "nan", "--no-plots"]),
    ("FMU asks to end the run (not an error)", ["run", "ends.toml", "--out", "ends",
                                                "--no-plots"]),
    ("Ctrl-C (SIGINT) or SIGTERM during a run", ["run", "slow.toml", "--out", "slow",
                                                 "--no-plots"]),
    ("`compare` of a folder that is no run", ["compare", "a-folder", "a-folder"]),
    ("`compare` of runs with no common signal", ["compare", "x.csv", "y.csv", "--out", "cmp"]),
]


def run_case(folder: Path, args: list[str]) -> tuple[int, str]:
    command = [sys.executable, "-m", "ccpp_cosim.cli", *args]
    if args[:2] == ["run", "slow.toml"]:
        process = subprocess.Popen(command, cwd=folder, stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True)
        csv = folder / "slow" / "slow.csv"
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and (not csv.exists() or csv.stat().st_size < 200):
            time.sleep(0.05)
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=60)
        return process.returncode, err
    done = subprocess.run(command, cwd=folder, capture_output=True, text=True, timeout=300)
    if args[0] == "run" and done.returncode == 0:
        return 0, next((line for line in done.stdout.splitlines() if "ended early" in line),
                       done.stdout.strip().splitlines()[-1])
    return done.returncode, done.stderr


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="ccpp_bad_inputs_") as tmp:
        folder = Path(tmp).resolve()
        files(folder)
        subprocess.run([sys.executable, "-m", "ccpp_cosim.cli", "run", "lag.toml", "--out",
                        "earlier", "--no-plots"], cwd=folder, check=True, capture_output=True)
        lines = ["# Bad inputs and their messages", "",
                 "Written by `scripts/bad_inputs_table.py`, which gives each input to the real "
                 "command. Exit 1 for every error (one line on stderr, no traceback unless "
                 "`--debug`), 130 for an interruption, 0 when an FMU ends the run.", "",
                 "| input | exit | message |", "| --- | --- | --- |"]
        for what, args in CASES:
            code, message = run_case(folder, args)
            text = " / ".join(line for line in message.strip().splitlines()) or "(none)"
            text = text.replace(str(folder) + "/", "").replace(str(folder), ".")
            text = text.replace(str(ROOT) + "/", "").replace("|", "\\|")
            shown = " ".join(f"`{a}`" if " " in a else a for a in args)
            lines.append(f"| {what}: `ccpp-cosim {shown}` | {code} | {text} |")
            print(f"{code:3d}  {what}: {text[:110]}")
    TABLE.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"table: {TABLE.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
