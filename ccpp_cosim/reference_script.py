"""The command line shared by the ``fmus/<name>/make_reference.py`` scripts.

Each script builds its FMU, runs the demo and writes ``reference/<model identifier>_ref.csv`` and
its plot into one folder: by default the script's own (to update the committed reference), or
``--out DIR`` (to reproduce it elsewhere, as the tests do, and compare).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path


def run_script(main: Callable[[Path], object], default_out: Path, doc: str | None) -> None:
    """Parse ``--out``, run ``main(out)`` and end the process (past pythonfmu's exit-time
    finaliser, see :func:`ccpp_cosim.master.components.exit_process`)."""
    from ccpp_cosim.master.components import exit_process

    parser = argparse.ArgumentParser(description=(doc or "").strip().split("\n")[0])
    parser.add_argument("--out", type=Path, default=default_out, metavar="DIR",
                        help="folder for reference/<id>_ref.csv and the plot "
                             f"(default: {default_out})")
    out: Path = parser.parse_args().out
    try:
        (out / "reference").mkdir(parents=True, exist_ok=True)
    except OSError as error:
        parser.exit(2, f"{parser.prog}: cannot write to {out}: {error.strerror}\n")
    exit_process(main(out), force=True)
