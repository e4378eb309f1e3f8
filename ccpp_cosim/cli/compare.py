"""``ccpp-cosim compare RUN RUN ...``: runs side by side, with their differences and a table."""

from __future__ import annotations

import argparse
from datetime import datetime
from pathlib import Path

NAME = "compare"
HELP = ("compare runs (run folders, out/<system>/latest, or results CSVs): the signals they "
        "share overlaid, their differences to the first, a table of means, RMS differences "
        "and settling times")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("runs", nargs="+", metavar="RUN", help="two or more runs; the first is "
                        "the reference the others are compared with")
    parser.add_argument("--signals", default=None, metavar="SIGNALS",
                        help="comma-separated signals to compare (default: every shared one)")
    parser.add_argument("--out", type=Path, default=None,
                        help="folder for compare.md and the plots (default: "
                             "out/compare/compare-<date>-<time>)")
    parser.add_argument("--no-plots", action="store_true", help="the table only")


def run(args: argparse.Namespace) -> int:
    from ccpp_cosim.master.compare import (common_signals, load_runs, plot_comparison,
                                           summarise, table_markdown)
    from ccpp_cosim.master.errors import ResultsError
    from ccpp_cosim.master.records import writable_folder

    if len(args.runs) < 2:
        raise ResultsError(args.runs[0], "give at least two runs to compare")
    runs = load_runs(args.runs)
    wanted = [s.strip() for s in args.signals.split(",") if s.strip()] if args.signals else None
    signals = common_signals(runs, wanted)
    out = args.out or Path("out") / "compare" / datetime.now().strftime("compare-%Y%m%d-%H%M%S")
    writable_folder(out, "--out" if args.out else "the output folder")
    table = table_markdown(summarise(runs, signals), runs[0].units)
    header = "\n".join(f"- {run.label}: {run.csv}" for run in runs)
    report = out / "compare.md"
    try:
        report.write_text(f"# Comparison (reference: {runs[0].label})\n\n{header}\n\n{table}",
                          encoding="utf-8")
    except OSError as error:
        raise ResultsError.from_os_error(error, report) from None
    print(table, end="")
    print(f"table: {report}")
    if not args.no_plots:
        for png in plot_comparison(runs, signals, out):
            print(f"plot: {png}")
    return 0
