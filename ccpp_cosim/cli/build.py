"""``ccpp-cosim build``: build every FMU (or the ones named) into one folder."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "build"
HELP = "build the FMUs from fmus/<name>/ into one output folder"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("names", nargs="*", metavar="NAME",
                        help="FMUs to build (folder names under fmus/); all when none")
    parser.add_argument("--out", type=Path, default=Path("out/fmus"), help="output folder")
    parser.add_argument("--fmi-version", choices=("2.0", "3.0"), default="2.0",
                        help="FMI 2.0 (default) or FMI 3.0 co-simulation FMUs, each with the "
                             "project's runtime for that version")


def run(args: argparse.Namespace) -> int:
    from ccpp_cosim.build import build_all
    from ccpp_cosim.master.records import writable_folder

    writable_folder(args.out, "--out")
    for fmu in build_all(args.out, args.names or None, fmi_version=args.fmi_version):
        print(fmu)
    return 0
