"""Built-in systems and scenarios: TOML files in this folder, run by name."""

from __future__ import annotations

from pathlib import Path

from ccpp_cosim.master.errors import SystemFileError

SYSTEMS_DIR = Path(__file__).resolve().parent
#: What ``ccpp-cosim run`` runs with no system named.
DEFAULT_SYSTEM = "ccpp"


def available() -> dict[str, Path]:
    """Built-in systems by name."""
    return {path.stem: path for path in sorted(SYSTEMS_DIR.glob("*.toml"))}


def describe(path: Path) -> str:
    """The first comment line of a system file, as its one-line description."""
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("#"):
            return line.lstrip("# ").strip()
    return ""


def listing() -> list[str]:
    """One line per built-in system: name, description, and which is the default."""
    return [f"{name:24s} {describe(path)}{' (default)' if name == DEFAULT_SYSTEM else ''}"
            for name, path in available().items()]


def resolve(name_or_path: str | None) -> Path:
    """A system file from a path, or a built-in system's name; None gives the default."""
    name = name_or_path or DEFAULT_SYSTEM
    candidate = Path(name)
    systems = available()
    if candidate.is_file():
        return candidate
    if candidate.suffix:
        raise SystemFileError(candidate, "file", "no such file")
    if name not in systems:
        raise SystemFileError(None, name, f"no such system file or built-in system "
                              f"(built-in: {', '.join(systems)})")
    return systems[name]
