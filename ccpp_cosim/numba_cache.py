"""A numba cache that survives an FMU being unpacked to a fresh folder on every load.

numba keys its on-disk cache by the source file's folder and modification time, so a kernel
loaded from a new temporary FMU folder misses the cache and compiles again (seconds) on every
load. This locator stores the compiled kernels of each ``ccpp_cosim`` subpackage (``bldc``,
``propeller``, …) under ``<tempdir>/ccpp-cosim-numba-cache/<package version>/<subpackage>/`` and
stamps them with a hash of the *content* of that subpackage's ``.py`` files and of the
subpackages it imports (whose kernels may be compiled into its own), so any copy of the same
code, wherever it is unpacked, reuses one cache, and any change to any of those files
invalidates it. It only ever writes below the temp dir.

Importing this module registers the locator (first in numba's list; it uses numba's
``CacheImpl._locator_classes``, stable across the pinned numba range). It answers only for files
in a ``ccpp_cosim`` subpackage and leaves every other numba user alone. Subpackages with kernels
import it before defining them.
"""

from __future__ import annotations

import hashlib
import re
import tempfile
from pathlib import Path

from numba.core import caching

from ccpp_cosim import __version__

CACHE_ROOT = Path(tempfile.gettempdir()) / "ccpp-cosim-numba-cache"


_SUBPACKAGE_IMPORT = re.compile(rb"^\s*(?:from|import)\s+ccpp_cosim\.(\w+)", re.MULTILINE)


def _folders_used(folder: Path) -> list[Path]:
    """``folder`` and every sibling subpackage its modules import, directly or not: a kernel
    compiled here may have those subpackages' kernels compiled into it (the vehicle's step
    calls the controller's PID), so their sources are part of its stamp."""
    found, pending = {folder}, [folder]
    while pending:
        for path in sorted(pending.pop().glob("*.py")):
            for name in _SUBPACKAGE_IMPORT.findall(path.read_bytes()):
                used = folder.parent / name.decode()
                if used.is_dir() and used not in found:
                    found.add(used)
                    pending.append(used)
    return sorted(found)


def _source_hash(folder: Path) -> str:
    digest = hashlib.sha256()
    for used in _folders_used(folder):
        for path in sorted(used.glob("*.py")):
            digest.update(f"{used.name}/{path.name}".encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def cache_dir(subpackage: str, namespace: str = "") -> Path:
    """Folder of this package version's compiled kernels of one subpackage; ``namespace``: the
    module namespace of an FMU's copy (ccpp_cosim.export.runtime_boot), whose module names the
    cached kernels refer to."""
    return CACHE_ROOT / __version__ / namespace / subpackage


def _subpackage(path: Path) -> str | None:
    """The subpackage name of a kernel source in a ``ccpp_cosim`` tree (source or unpacked FMU)."""
    folder = path.resolve().parent
    root = folder.parent
    if root.name == "ccpp_cosim" and (root / "numba_cache.py").is_file():
        return folder.name
    return None


class PackageKernelCacheLocator(caching._CacheLocator):
    """Cache locator for njit kernels defined in ``ccpp_cosim/<subpackage>/*.py``."""

    _stamps: dict[str, str] = {}

    def __init__(self, py_func, py_file: str, subpackage: str) -> None:
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._subpackage = subpackage
        module = py_func.__module__ or ""
        self._namespace = module[:module.index(".ccpp_cosim.")] if ".ccpp_cosim." in module else ""
        folder = str(Path(py_file).resolve().parent)
        if folder not in self._stamps:
            self._stamps[folder] = _source_hash(Path(folder))
        self._stamp = self._stamps[folder]

    def get_cache_path(self) -> str:
        return str(cache_dir(self._subpackage, self._namespace))

    def get_source_stamp(self) -> str:
        return self._stamp

    def get_disambiguator(self) -> str:
        return str(self._lineno)

    @classmethod
    def from_function(cls, py_func, py_file: str):
        path = Path(py_file)
        subpackage = _subpackage(path) if path.is_file() else None
        if subpackage is None:
            return None
        locator = cls(py_func, py_file, subpackage)
        try:
            locator.ensure_cache_path()
        except OSError:
            return None
        return locator


def register() -> None:
    """Put the locator first in numba's list (idempotent)."""
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl")
    locators = impl._locator_classes
    if PackageKernelCacheLocator not in locators:
        locators.insert(0, PackageKernelCacheLocator)


register()

__all__ = ["PackageKernelCacheLocator", "cache_dir", "register", "CACHE_ROOT"]
