"""Does the suite catch ten deliberate mistakes? Each applied alone to a scratch copy of the repo.

The mistakes are the kind a rewrite makes without noticing: a transposed digit in a published
coefficient, the master stepping in declaration order, the PID integrating the weighted error,
one motor constant for the other, a sign, an off-by-one, a unit factor, Jacobi reading outputs
already updated in the same step, a CRC polynomial, two blades swapped. For each one the script
copies the change into ``<work>/repo`` (a copy of the working tree, never the tree itself), runs
the tests relevant to it (``pytest -x``) with its own TMPDIR, reports *caught* (and by which test)
or *NOT caught*, and puts the file back before the next. Exit status 0 only if all are caught.

``python scripts/known_mistakes.py`` (all), ``--only 3 7`` (some), ``--list`` (what they are).
"""

from __future__ import annotations

import argparse
import glob
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from scratch_copy import copy_repository, describe

REPO = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Mistake:
    title: str
    path: str
    old: str
    new: str
    tests: tuple[str, ...]      # glob patterns relative to the repository


CRC_0X8005 = '''    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc'''

MISTAKES: tuple[Mistake, ...] = (
    Mistake("Table 1 p2,14 with two digits transposed (0.058512821 -> 0.058152821)",
            "ccpp_cosim/linkage/polynomial.py", "0.058512821", "0.058152821",
            ("tests/test_*linkage*.py",)),
    Mistake("master steps the components in declaration order, not dependency order",
            "ccpp_cosim/master/graph.py",
            "        chosen = ready[0] if ready else remaining[0]",
            "        chosen = remaining[0]",
            ("tests/test_*master*.py",)),
    Mistake("PID integral acts on the set-point-weighted error b*r - y instead of r - y",
            "ccpp_cosim/controller/pid.py",
            "increment = k[C_KI_H] * error",
            "increment = k[C_KI_H] * (k[C_B] * setpoint - measurement)",
            ("tests/test_*controller*.py",)),
    Mistake("motor torque constant kt given the value of ke (0.17 % apart)",
            "ccpp_cosim/bldc/motor.py", "p[ix.P_KT] = self.kt", "p[ix.P_KT] = self.ke",
            ("tests/test_*bldc*.py",)),
    Mistake("sign flip: profile drag reduces the blade-element torque (cl*v - cd*Omega r)",
            "ccpp_cosim/propeller/sections.py",
            "f_q = half_rho_c_w * (cl * v_through + cd * speed_t)",
            "f_q = half_rho_c_w * (cl * v_through - cd * speed_t)",
            ("tests/test_*propeller*.py",)),
    Mistake("protocol off-by-one: a frame of exactly MAX_FRAME bytes is refused (> becomes >=)",
            "ccpp_cosim/hw/protocol.py",
            "if len(body) + CRC_BYTES > MAX_FRAME:",
            "if len(body) + CRC_BYTES >= MAX_FRAME:",
            ("tests/test_*hw_protocol*.py", "tests/test_pins_protocol.py")),
    Mistake("unit factor rad/s -> rpm of 60/pi instead of 60/(2 pi) (motor speed outputs)",
            "ccpp_cosim/bldc/step.py",
            "RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)",
            "RAD_S_TO_RPM = 60.0 / math.pi",
            ("tests/test_*bldc*.py",)),
    Mistake("Jacobi reads each component's new outputs before the next one takes its inputs",
            "ccpp_cosim/master/runner.py",
            "            for component, _, converts in active:\n"
            "                if converts:\n"
            "                    self._convert_inputs(component.name)\n"
            "                component.write_inputs(buses, time)\n"
            "            for component, dt, _ in active:\n"
            "                if (ended := component.do_step(time, dt)) is not None:\n"
            "                    self._note_end(ended)\n",
            "            for component, dt, converts in active:\n"
            "                if converts:\n"
            "                    self._convert_inputs(component.name)\n"
            "                component.write_inputs(buses, time)\n"
            "                if (ended := component.do_step(time, dt)) is not None:\n"
            "                    self._note_end(ended)\n"
            "                component.read_outputs(buses, time + dt)\n",
            ("tests/test_*master*.py",)),
    Mistake("CRC-16 with polynomial 0x8005 instead of CCITT's 0x1021 (same init, same width)",
            "ccpp_cosim/hw/protocol.py",
            "    return binascii.crc_hqx(data, 0xFFFF)", CRC_0X8005,
            ("tests/test_*hw_protocol*.py", "tests/test_pins_protocol.py")),
    Mistake("blades 2 and 4 swapped: blade i at shaft angle - (i-1)*90 deg instead of +",
            "ccpp_cosim/linkage/blades.py",
            "(shaft_angle_rad + i * 2.0 * math.pi / n_blades)",
            "(shaft_angle_rad - i * 2.0 * math.pi / n_blades)",
            ("tests/test_*linkage*.py",)),
)


def test_files(root: Path, patterns: tuple[str, ...]) -> list[str]:
    found = sorted({str(Path(path).relative_to(root)) for pattern in patterns
                    for path in glob.glob(str(root / pattern))})
    return found


def first_failure(output: str) -> str:
    for line in output.splitlines():
        if line.startswith(("FAILED ", "ERROR ")):
            return line.split(" ", 1)[1].split(" - ")[0]
    return "(exit status only)"


def check(mistake: Mistake, root: Path, env: dict[str, str], timeout: float) -> tuple[str, str]:
    """Apply one mistake, run its tests, restore: (verdict, detail)."""
    path = root / mistake.path
    original = path.read_text(encoding="utf-8")
    if original.count(mistake.old) != 1:
        return "NOT APPLIED", f"the text to change is not (once) in {mistake.path}: the source moved on"
    tests = test_files(root, mistake.tests)
    if not tests:
        return "NOT APPLIED", f"no test file matches {' '.join(mistake.tests)}"
    path.write_text(original.replace(mistake.old, mistake.new), encoding="utf-8")
    try:
        command = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests]
        try:
            result = subprocess.run(command, cwd=root, env=env, capture_output=True, text=True,
                                    timeout=timeout)
        except subprocess.TimeoutExpired:
            return "caught", f"tests ran past {timeout:.0f} s"
    finally:
        path.write_text(original, encoding="utf-8")
    summary = (result.stdout.strip().splitlines() or [""])[-1]
    if result.returncode == 0:
        return "NOT caught", f"{summary} ({' '.join(tests)})"
    if result.returncode in (1,) and "failed" in summary:
        return "caught", first_failure(result.stdout)
    return "caught?", f"pytest exit {result.returncode} without a failing test: {summary}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description="Apply ten deliberate mistakes one at a time to a scratch copy of the repo "
                    "and report whether the relevant tests catch each.")
    parser.add_argument("--only", type=int, nargs="+", metavar="N", help="only these mistakes (1-10)")
    parser.add_argument("--work", type=Path, default=Path(tempfile.gettempdir()) / "ccpp-known-mistakes",
                        help="scratch folder for the copy and the tests' TMPDIR (default: $TMPDIR/ccpp-known-mistakes)")
    parser.add_argument("--timeout", type=float, default=600.0, help="seconds per mistake (default: 600)")
    parser.add_argument("--commit", metavar="REV", default=None,
                        help="copy this commit (default: the working tree)")
    parser.add_argument("--keep", action="store_true", help="keep the scratch folder afterwards")
    parser.add_argument("--list", action="store_true", help="list the mistakes and stop")
    args = parser.parse_args(argv)
    chosen = args.only or list(range(1, len(MISTAKES) + 1))
    bad = [n for n in chosen if not 1 <= n <= len(MISTAKES)]
    if bad:
        parser.error(f"no mistake number {', '.join(map(str, bad))} (1-{len(MISTAKES)})")
    if args.list:
        for n in chosen:
            m = MISTAKES[n - 1]
            print(f"{n:2}. {m.title}\n    {m.path}; tests {' '.join(m.tests)}")
        return 0
    work = args.work.resolve()
    if work == REPO or REPO in work.parents:
        print(f"error: --work {work} is inside the repository; the mistakes go to a copy elsewhere",
              file=sys.stderr)
        return 2
    root = work / "repo"
    tmp = work / "tmp"
    try:
        source = describe(args.commit)
        print(f"copying the {source} to {root}", flush=True)
        copy_repository(root, args.commit)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    tmp.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, TMPDIR=str(tmp), PYTHONDONTWRITEBYTECODE="1")
    rows = []
    try:
        for n in chosen:
            mistake = MISTAKES[n - 1]
            print(f"[{n}/{len(MISTAKES)}] {mistake.title} ...", flush=True)
            started = time.monotonic()
            verdict, detail = check(mistake, root, env, args.timeout)
            seconds = time.monotonic() - started
            print(f"[{n}/{len(MISTAKES)}] {verdict}: {detail} ({seconds:.0f} s)", flush=True)
            rows.append((n, mistake.title, mistake.path, verdict, detail))
    except KeyboardInterrupt:
        print("error: interrupted; the working tree was never touched", file=sys.stderr)
        return 130
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    print("\n| # | mistake | file | result | by |\n| --- | --- | --- | --- | --- |")
    for n, title, path, verdict, detail in rows:
        print(f"| {n} | {title} | `{path}` | {verdict} | {re.sub(r'[|]', '/', detail)} |")
    return 0 if all(row[3] == "caught" for row in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
