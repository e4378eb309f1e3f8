"""``resources/requirements.txt``: what an FMU needs installed besides what it bundles.

The FMU's Python files are read (not run) for their import statements; every imported top-level
module that is neither bundled in ``resources`` nor in the standard library is mapped to the
installed distribution that provides it, pinned at the version this build used. That is the
file ``pythonfmu deploy`` reads, and the one the runtime names when a module is missing.
"""

from __future__ import annotations

import ast
import sys
from importlib import metadata

REQUIREMENTS = "resources/requirements.txt"


def _imports(source: bytes, module: str, is_package: bool) -> set[str]:
    """Absolute names this module imports (``from a import b`` also gives ``a.b``)."""
    try:
        tree = ast.parse(source)
    except SyntaxError:
        return set()
    names = set()
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                parts = parts[:len(parts) - node.level + 1]
                base = ".".join([*parts, base] if base else parts)
            names.add(base)
            names.update(f"{base}.{alias.name}" for alias in node.names)
    return {name for name in names if name}


def _bundled_sources(files: dict[str, bytes]) -> dict[str, tuple[bytes, bool]]:
    """Module name → (source, is package) for the Python files in ``resources/``."""
    modules = {}
    for name, data in files.items():
        if not (name.startswith("resources/") and name.endswith(".py")):
            continue
        parts = name[len("resources/"):-3].split("/")
        is_package = parts[-1] == "__init__"
        modules[".".join(parts[:-1] if is_package else parts)] = (data, is_package)
    return modules


def external_imports(files: dict[str, bytes], entry: str) -> set[str]:
    """Top-level names of the non-bundled modules reachable from the module ``entry``."""
    bundled = _bundled_sources(files)
    seen, pending, external = set(), [entry], set()
    while pending:
        module = pending.pop()
        if module in seen:
            continue
        seen.add(module)
        if module not in bundled:
            if module.partition(".")[0] not in {m.partition(".")[0] for m in bundled}:
                external.add(module.partition(".")[0])
            continue
        parent = module.rpartition(".")[0]
        if parent:
            pending.append(parent)
        pending.extend(_imports(*bundled[module][:1], module, bundled[module][1]))
    return external - set(sys.stdlib_module_names) - {"__future__"}


def requirements_text(files: dict[str, bytes]) -> str:
    """requirements.txt for an FMU whose archive holds ``files`` (archive name → content)."""
    entry = files.get("resources/slavemodule.txt", b"").decode("utf-8").strip()
    providers = metadata.packages_distributions()
    lines, unknown = set(), []
    for module in sorted(external_imports(files, entry)):
        distributions = providers.get(module)
        if not distributions:
            unknown.append(module)
            continue
        for distribution in distributions:
            lines.add(f"{distribution}=={metadata.version(distribution)}")
    header = ("# Python packages this FMU imports (besides the ones bundled in resources/),\n"
              "# as built: install with  python -m pip install -r requirements.txt\n")
    note = "".join(f"# also imported, provider not known to this build: {m}\n" for m in unknown)
    return header + "".join(f"{line}\n" for line in sorted(lines, key=str.lower)) + note
