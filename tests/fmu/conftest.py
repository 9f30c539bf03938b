"""Fixtures for the FMU tests: the hand-written third-party FMU and broken variants."""

from __future__ import annotations

from pathlib import Path

import pytest
from fmu_testing import binary_member, compile_fmu_library, zip_fmu

THIRDPARTY = Path(__file__).parent / "thirdparty"


@pytest.fixture(scope="session")
def thirdparty_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The MassSpring FMU (``"ok"``) and variants: ``"me_only"``, ``"fmi1"``,
    ``"no_md"`` (zip without modelDescription.xml) and ``"not_zip"``."""
    root = tmp_path_factory.mktemp("thirdparty")
    lib = compile_fmu_library(THIRDPARTY / "mass_spring.c", root / "MassSpring.so")
    md = (THIRDPARTY / "modelDescription.xml").read_text()
    binary = binary_member("MassSpring")
    out = {
        "ok": zip_fmu({"modelDescription.xml": md.encode(), binary: lib}, root / "MassSpring.fmu"),
        "me_only": zip_fmu(
            {"modelDescription.xml": md.replace(
                'CoSimulation modelIdentifier="MassSpring" '
                'canHandleVariableCommunicationStepSize="true"',
                'ModelExchange modelIdentifier="MassSpring"').encode(),
             binary: lib},
            root / "MassSpringME.fmu",
        ),
        "fmi1": zip_fmu(
            {"modelDescription.xml": (
                b'<?xml version="1.0" encoding="UTF-8"?>\n'
                b'<fmiModelDescription fmiVersion="1.0" modelName="Old" modelIdentifier="Old" '
                b'guid="{0}" numberOfContinuousStates="0" numberOfEventIndicators="0">'
                b'<ModelVariables/></fmiModelDescription>\n')},
            root / "Old.fmu",
        ),
        "no_md": zip_fmu({"resources/readme.txt": b"nothing here"}, root / "Empty.fmu"),
    }
    not_zip = root / "NotAZip.fmu"
    not_zip.write_text("this is not a zip archive")
    out["not_zip"] = not_zip
    return out
