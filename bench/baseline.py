"""Old against new in one benchmark run: a measurement done by this checkout's code and by an
earlier commit's, each in a subprocess of its own (``PYTHONPATH`` at the tree it measures).

A bench script offers its measurements as workers (``python bench/<script>.py --worker NAME
JSON``, printing one JSON line); :func:`measure` runs one under a given tree. The earlier
commit's tree is a ``git archive`` copy made once per run (scripts/scratch_copy.py).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
#: The commit before the master's native stepper (issues 14, 15, 19).
BASE_COMMIT = "a22632a"


def base_tree(folder: Path, commit: str = BASE_COMMIT) -> Path:
    """A copy of ``commit``'s tree in ``folder`` (made here, replaced if there), or the copy
    that ``$CCPP_BENCH_BASE`` names, as it is (a tree outside a clone)."""
    given = os.environ.get("CCPP_BENCH_BASE")
    if given:
        return Path(given)
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        from scratch_copy import copy_repository
    finally:
        sys.path.pop(0)
    copy_repository(folder, commit)
    return folder


def measure(tree: Path, script: Path, worker: str, arguments: dict[str, Any],
            environment: dict[str, str] | None = None) -> Any:
    """Run ``script``'s worker ``worker`` with ``arguments`` on the code of ``tree``; its
    result (the JSON of the last line it printed)."""
    env = {**os.environ, "PYTHONPATH": str(tree), **(environment or {})}
    done = subprocess.run([sys.executable, str(script), "--worker", worker,
                           json.dumps(arguments)], capture_output=True, text=True, env=env,
                          cwd=tree, timeout=3600)
    lines = done.stdout.strip().splitlines()
    if done.returncode != 0 or not lines:
        raise RuntimeError(f"{worker} on {tree} failed ({done.returncode}): "
                           f"{done.stderr.strip()[-800:]}")
    return json.loads(lines[-1])
