"""Run records: a folder per run, and what ``run.json`` says about where a run came from.

``ccpp-cosim run`` puts each run in ``out/<system>/<system>-<YYYYmmdd-HHMMSS>/`` (a suffix
``-2``, ``-3``… for runs started in the same second) and points ``out/<system>/latest`` at the
newest, so no run replaces another. An explicit ``--out DIR`` writes into DIR itself and
refuses a DIR that already holds a run (a ``run.json``) unless told to overwrite.
"""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
import sys
from collections.abc import Mapping
from datetime import datetime
from pathlib import Path
from typing import Any

from ccpp_cosim.master.errors import ResultsError

LATEST = "latest"
RUN_FILE = "run.json"


def _versions() -> dict[str, str]:
    from ccpp_cosim import __version__

    versions = {"ccpp_cosim": __version__, "python": platform.python_version()}
    for package in ("fmpy", "numpy", "pythonfmu"):
        try:
            from importlib.metadata import version

            versions[package] = version(package)
        except Exception:
            versions[package] = "not installed"
    return versions


def _commit() -> str | None:
    """The project's git commit (with ``+dirty`` for uncommitted changes), when it is a clone."""
    root = Path(__file__).resolve().parents[2]
    if not (root / ".git").exists():
        return None
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                              text=True, timeout=5)
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--",
                                "ccpp_cosim", "fmus"], capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    if head.returncode != 0:
        return None
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def file_hash(path: Path) -> str | None:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def run_record(system: Any, components: Mapping[str, Any], started: datetime,
               ended: datetime) -> dict[str, Any]:
    """The provenance part of ``run.json``: system file and hash, overrides, versions, FMU
    GUIDs, machine, start and end times."""
    path = system.path
    return {
        "system_file": str(path) if path else None,
        "system_file_sha256": file_hash(path) if path else None,
        "overrides": {name: value for name, value in system.overrides},
        "versions": {**_versions(), "ccpp_cosim_commit": _commit()},
        "fmus": {name: {"guid": c.guid, "file": str(getattr(c, "path", ""))}
                 for name, c in components.items() if c.guid},
        "machine": {"host": platform.node(), "platform": platform.platform(),
                    "cpus": os.cpu_count(), "python": sys.executable},
        "started": started.isoformat(timespec="milliseconds"),
        "ended": ended.isoformat(timespec="milliseconds"),
    }


def writable_folder(path: Path, what: str) -> None:
    """Create ``path`` (and parents) or say in one line why it cannot be."""
    if path.exists() and not path.is_dir():
        raise ResultsError(path, f"{what} is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ResultsError.from_os_error(error, path) from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise ResultsError(path, f"{what} is not writable")


def can_create(path: Path, what: str) -> None:
    """Say in one line why the folder ``path`` could not be made or written, without making it."""
    path = Path(path)
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise ResultsError(existing, f"is a file, so {what} {path} cannot be made")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ResultsError(existing, f"is not writable, so {what} {path} cannot be made")


def new_run_folder(root: Path, system_name: str, now: datetime | None = None) -> Path:
    """A fresh ``<root>/<system>/<system>-<timestamp>[-N]`` folder, created."""
    parent = Path(root) / system_name
    writable_folder(parent, "the output folder")
    stamp = (now or datetime.now()).strftime("%Y%m%d-%H%M%S")
    for n in range(1, 1000):
        folder = parent / (f"{system_name}-{stamp}" + (f"-{n}" if n > 1 else ""))
        try:
            folder.mkdir()
            return folder
        except FileExistsError:
            continue
        except OSError as error:
            raise ResultsError.from_os_error(error, folder) from None
    raise ResultsError(parent, "no free run folder name for this second")


def point_latest(folder: Path) -> Path | None:
    """Point ``<folder's parent>/latest`` at ``folder`` (replacing the link atomically); None
    where links cannot be made (the run is still in its folder)."""
    link = folder.parent / LATEST
    staging = folder.parent / f".{LATEST}-{os.getpid()}"
    try:
        staging.unlink(missing_ok=True)
        staging.symlink_to(folder.name, target_is_directory=True)
        os.replace(staging, link)
    except OSError:
        return None
    return link


def explicit_out(path: Path, overwrite: bool) -> Path:
    """An ``--out`` folder given by the user: created, writable, and holding no earlier run
    unless ``overwrite``."""
    path = Path(path)
    writable_folder(path, "--out")
    if (path / RUN_FILE).exists() and not overwrite:
        raise ResultsError(path, f"holds an earlier run ({RUN_FILE}); give another --out, or "
                           "--overwrite to replace it")
    return path


def writable_file(path: Path, what: str) -> Path:
    """A file about to be written (``--out FILE``): its folder made, and not a folder itself."""
    path = Path(path)
    if path.is_dir():
        raise ResultsError(path, f"{what} is a folder, not a file")
    writable_folder(path.parent, f"the folder of {what}")
    if path.exists() and not os.access(path, os.W_OK):
        raise ResultsError(path, f"{what} is not writable")
    return path


def resolve_run(reference: str | Path) -> tuple[Path, dict[str, Any]]:
    """A run folder (or its ``latest`` link, or a results CSV) as (CSV path, run.json data)."""
    import json

    path = Path(reference)
    if path.is_dir():
        record = path / RUN_FILE
        if not record.is_file():
            raise ResultsError(path, f"is not a run folder (no {RUN_FILE})")
        try:
            data = json.loads(record.read_text(encoding="utf-8"))
        except (OSError, ValueError) as error:
            raise ResultsError(record, f"cannot be read: {error}") from None
        csv = path / str(data.get("csv", ""))
        if not csv.is_file():
            raise ResultsError(path, f"has no results file {data.get('csv')!r}")
        return csv, data
    if path.is_file() and path.suffix == ".csv":
        return path, {}
    raise ResultsError(path, "no such run folder or results CSV")
