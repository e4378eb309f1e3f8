"""``ccpp-cosim export-ssp``: a system as an SSP 1.0 archive (.ssd, FMUs, .ssv parameter sets)."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "export-ssp"
HELP = "write a system (default: the CCPP default system) as an SSP 1.0 archive (.ssp)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("system", nargs="?",
                        help="system file (.toml/.json/.ssp/.ssd) or built-in name")
    parser.add_argument("--out", type=Path, default=None,
                        help="the archive to write (default: out/<system name>.ssp)")
    parser.add_argument("--fmu-dir", type=Path, default=None,
                        help="use prebuilt FMUs from this folder (ccpp-cosim build)")


def run(args: argparse.Namespace) -> int:
    from ccpp_cosim import systems
    from ccpp_cosim.export.ssp import export_ssp, lost_in_plain_ssp
    from ccpp_cosim.master import load_system

    spec = load_system(systems.resolve(args.system))
    out = args.out or Path("out") / f"{spec.name}.ssp"
    if out.suffix != ".ssp":
        from ccpp_cosim.master.errors import SystemFileError

        raise SystemFileError(None, "--out", f"{out} must end in .ssp")
    from ccpp_cosim.master.records import writable_file

    writable_file(out, "--out" if args.out else "the archive")
    path = export_ssp(spec, out, fmu_dir=args.fmu_dir)
    print(f"{spec.name}: {len(spec.components)} components, {len(spec.connections)} connections "
          f"-> {path}")
    lost = lost_in_plain_ssp(spec)
    if lost:
        print("kept only in the ccpp-cosim annotation (tools reading plain SSP 1.0 lose it):")
        for line in lost:
            print(f"  {line}")
    return 0
