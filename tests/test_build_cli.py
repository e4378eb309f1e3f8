"""`ccpp-cosim build` builds every FMU into one folder and `ccpp-cosim validate` passes them all."""

from __future__ import annotations

import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest

from ccpp_cosim.build import discover
from ccpp_cosim.cli import main


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("fmus")
    assert main(["build", "--out", str(out)]) == 0
    return out


def test_build_makes_one_fmu_per_wrapper(built: Path) -> None:
    expected = {f"{source.model_identifier}.fmu" for source in discover().values()}
    assert {p.name for p in built.glob("*.fmu")} == expected
    assert {"CcppBldc.fmu", "CcppLinkage.fmu", "CcppPropeller.fmu"} <= expected


def test_validate_reports_no_problem_for_any_built_fmu(built: Path, capsys) -> None:
    assert main(["validate", str(built)]) == 0
    out = capsys.readouterr().out
    assert out.count(": ok") == len(list(built.glob("*.fmu")))


def test_every_fmu_carries_its_code_units_and_documentation(built: Path) -> None:
    for fmu in built.glob("*.fmu"):
        with zipfile.ZipFile(fmu) as archive:
            names = set(archive.namelist())
            root = ET.fromstring(archive.read("modelDescription.xml"))
        assert "resources/ccpp_cosim/model.py" in names, fmu.name
        assert "documentation/index.html" in names, fmu.name
        defined = {unit.get("name") for unit in root.iter("Unit")}
        for scalar in root.iter("ScalarVariable"):
            assert scalar.get("description"), (fmu.name, scalar.get("name"))
            real = scalar.find("Real")
            if real is not None and real.get("unit"):
                assert real.get("unit") in defined, (fmu.name, scalar.get("name"))
            if scalar.get("causality") == "output":
                # computed in initialisation: calculated, and listed as an initial unknown
                assert scalar.get("initial") == "calculated", (fmu.name, scalar.get("name"))


def test_validate_without_fmus_says_to_build_first(tmp_path: Path, capsys) -> None:
    assert main(["validate", str(tmp_path / "none.fmu")]) == 1
    assert "ccpp-cosim build" in capsys.readouterr().err
