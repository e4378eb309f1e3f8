"""``ccpp-cosim info``: what FMUs and systems there are, and an FMU's variables."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "info"
HELP = "list the FMUs and built-in systems, or show one FMU's variables"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("target", nargs="?", help="an FMU file or an FMU name (fmus/<name>)")


def _print_variables(rows: list[tuple[str, ...]]) -> None:
    header = ("name", "causality", "type", "unit", "start", "description")
    widths = [max(len(str(r[k])) for r in [header, *rows]) for k in range(5)]
    for row in [header, *rows]:
        print("  ".join(str(v).ljust(w) for v, w in zip(row[:5], widths)) + "  " + str(row[5]))


def run(args: argparse.Namespace) -> int:
    from ccpp_cosim import systems
    from ccpp_cosim.build import BuildError, discover

    sources = discover()
    if args.target is None:
        print("FMUs (ccpp-cosim build):")
        for name, source in sources.items():
            doc = (source.model_class.__doc__ or "").strip().split("\n")[0]
            print(f"  {name:12s} {source.model_identifier:22s} {doc}")
        print("Systems and scenarios (ccpp-cosim run NAME):")
        for line in systems.listing():
            print(f"  {line}")
        return 0
    if args.target in sources:
        model = sources[args.target].model_class
        print(f"{sources[args.target].model_identifier}: {(model.__doc__ or '').strip()}\n")
        _print_variables([(v.name, v.causality, v.type, v.unit, repr(v.start), v.description)
                          for v in model.variables])
        return 0
    path = Path(args.target)
    if not path.is_file():
        raise BuildError(f"{args.target}: neither an FMU file nor an FMU name "
                         f"(known: {', '.join(sources)})")
    from fmpy import read_model_description

    md = read_model_description(str(path))
    print(f"{md.modelName} (FMI {md.fmiVersion}): {md.description or ''}\n")
    _print_variables([(v.name, v.causality, v.type, v.unit or "", str(v.start), v.description or "")
                      for v in md.modelVariables])
    return 0
