"""The scratch copy of the repository that scripts/mutation_run.py and scripts/known_mistakes.py
change: a copy of the working tree or of a commit, so the working tree is never touched."""

from __future__ import annotations

import io
import shutil
import subprocess
import tarfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def describe(commit: str | None) -> str:
    """What a copy is made from: "commit <full id>", or "working tree"."""
    if commit is None:
        return "working tree"
    found = subprocess.run(["git", "rev-parse", "--verify", f"{commit}^{{commit}}"], cwd=REPO,
                           capture_output=True, text=True)
    if found.returncode != 0:
        raise ValueError(f"no commit {commit!r} in {REPO}")
    return f"commit {found.stdout.strip()}"


def _copy_working_files(destination: Path, pattern: str = ".") -> None:
    """The working tree's tracked and untracked-but-not-ignored files matching ``pattern``."""
    listing = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard",
                              "--", pattern], cwd=REPO, capture_output=True, check=True).stdout.decode()
    for name in filter(None, listing.split("\0")):
        if (REPO / name).is_file():
            (destination / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, destination / name)


def copy_repository(destination: Path, commit: str | None = None,
                    pins_from_working_tree: bool = False) -> None:
    """A fresh copy of the working tree, or of a commit's tree (``commit``), optionally with the
    working tree's pins ``tests/test_pins_*.py`` and ``tests/test_*_mutants.py`` over the
    commit's (the tests a survivor review adds; the rest of the suite may need newer code than
    the commit's). The copy is what gets changed, never the working tree."""
    if destination.exists():
        shutil.rmtree(destination)
    destination.mkdir(parents=True)
    if commit is None:
        _copy_working_files(destination)
        return
    archive = subprocess.run(["git", "archive", "--format=tar", commit.removeprefix("commit ")],
                             cwd=REPO, capture_output=True)
    if archive.returncode != 0:
        raise ValueError(f"no commit {commit!r}: {archive.stderr.decode().strip()}")
    with tarfile.open(fileobj=io.BytesIO(archive.stdout)) as tar:
        tar.extractall(destination, filter="data")
    if pins_from_working_tree:
        for pattern in ("tests/test_pins_*.py", "tests/test_*_mutants.py"):
            _copy_working_files(destination, pattern)
