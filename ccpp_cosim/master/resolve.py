"""Turn component specs into components: build FMUs on demand, import model classes."""

from __future__ import annotations

import hashlib
import importlib
import os
import tempfile
from pathlib import Path
from typing import Literal

from ccpp_cosim.build import PACKAGE_DIR, BuildError, FmuSource, build_fmu, discover, fmu_source
from ccpp_cosim.master.components import Component, FmuComponent, ModelComponent
from ccpp_cosim.master.errors import SystemFileError
from ccpp_cosim.master.spec import ComponentSpec, SystemSpec
from ccpp_cosim.model import Model

Mode = Literal["fmu", "in-process"]


def fmu_cache_root() -> Path:
    """Where FMUs built on demand are kept between runs (inside the temp dir)."""
    return Path(tempfile.gettempdir()) / "ccpp_cosim-fmus"


def _fingerprint(source: FmuSource) -> str:
    digest = hashlib.sha256()
    # Everything an FMU carries from the package: its code, the runtime's C sources, data tables.
    files = sorted(path for path in PACKAGE_DIR.rglob("*")
                   if path.is_file() and "__pycache__" not in path.parts) + [source.script]
    if source.readme.is_file():
        files.append(source.readme)
    for path in files:
        digest.update(str(path.relative_to(path.anchor)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def built_fmu(source: FmuSource, fmu_dir: Path | None = None) -> Path:
    """The FMU of a wrapper: from ``fmu_dir`` if it holds one, else built once into the cache."""
    if fmu_dir is not None:
        candidate = Path(fmu_dir) / f"{source.model_identifier}.fmu"
        if candidate.is_file():
            return candidate
    target_dir = fmu_cache_root() / _fingerprint(source)
    target = target_dir / f"{source.model_identifier}.fmu"
    if not target.is_file():
        staging = Path(tempfile.mkdtemp(prefix="staging_", dir=_ensure(fmu_cache_root())))
        built = build_fmu(source, staging)
        target_dir.mkdir(parents=True, exist_ok=True)
        os.replace(built, target)
        staging.rmdir()
    return target


def _ensure(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    return path


def _import_model(reference: str, system: SystemSpec, item: str) -> type[Model]:
    module_name, _, class_name = reference.partition(":")
    try:
        cls = getattr(importlib.import_module(module_name), class_name)
    except (ImportError, AttributeError) as error:
        raise SystemFileError(system.path, item, f"cannot import {reference!r}: {error}") from None
    if not (isinstance(cls, type) and issubclass(cls, Model)):
        raise SystemFileError(system.path, item, f"{reference!r} is not a ccpp_cosim Model")
    return cls


def _wrapper(reference: str, system: SystemSpec, item: str) -> FmuSource:
    try:
        if reference.endswith(".py"):
            if not Path(reference).is_file():
                raise SystemFileError(system.path, item, f"no FMU wrapper script {reference}")
            return fmu_source(Path(reference))
        sources = discover()
    except BuildError as error:
        raise SystemFileError(system.path, item, str(error)) from None
    if reference not in sources:
        raise SystemFileError(system.path, item,
                              f"no FMU named {reference!r} (known: {', '.join(sources)})")
    return sources[reference]


def make_component(spec: ComponentSpec, system: SystemSpec, mode: Mode,
                   fmu_dir: Path | None = None) -> Component:
    item = f"components.{spec.name}"
    if spec.fmu is not None and spec.fmu.endswith(".fmu"):
        if not Path(spec.fmu).is_file():
            raise SystemFileError(system.path, f"{item}.fmu", f"no such file {spec.fmu}")
        return FmuComponent(spec.name, Path(spec.fmu))
    source = _wrapper(spec.fmu, system, f"{item}.fmu") if spec.fmu is not None else None
    if mode == "fmu" and source is not None:
        try:
            return FmuComponent(spec.name, built_fmu(source, fmu_dir))
        except BuildError as error:
            raise SystemFileError(system.path, f"{item}.fmu", str(error)) from None
    model_class = (_import_model(spec.model, system, f"{item}.model") if spec.model is not None
                   else source.model_class)
    return ModelComponent(spec.name, model_class)
