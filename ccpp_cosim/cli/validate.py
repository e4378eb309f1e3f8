"""``ccpp-cosim validate``: fmpy's validation of built FMUs."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "validate"
HELP = "validate FMUs with fmpy (model description, schema, initial unknowns)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("fmus", nargs="*", type=Path, metavar="FMU",
                        help="FMU files or folders of FMUs (default: out/fmus)")


def fmu_files(paths: list[Path]) -> list[Path]:
    files: list[Path] = []
    for path in paths:
        files.extend(sorted(path.glob("*.fmu")) if path.is_dir() else [path])
    return files


def run(args: argparse.Namespace) -> int:
    from fmpy.validation import validate_fmu

    from ccpp_cosim.build import BuildError

    places = args.fmus or [Path("out/fmus")]
    files = fmu_files(places)
    missing = [str(f) for f in files if not f.is_file()]
    if not files or missing:
        raise BuildError(f"no FMU at {', '.join(missing or map(str, places))} "
                         "(run 'ccpp-cosim build' first)")
    failures = 0
    for fmu in files:
        problems = validate_fmu(str(fmu))
        print(f"{fmu}: {'ok' if not problems else f'{len(problems)} problem(s)'}")
        for problem in problems:
            print(f"  - {problem}")
        failures += bool(problems)
    return 1 if failures else 0
