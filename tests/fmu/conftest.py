"""Fixtures for the FMU tests: the hand-written third-party FMU and broken variants."""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import pytest

THIRDPARTY = Path(__file__).parent / "thirdparty"


def _zip(files: dict[str, Path | bytes], out: Path) -> Path:
    with zipfile.ZipFile(out, "w") as zf:
        for name, content in files.items():
            if isinstance(content, Path):
                zf.write(content, name)
            else:
                zf.writestr(name, content)
    return out


@pytest.fixture(scope="session")
def thirdparty_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The MassSpring FMU (``"ok"``) and variants: ``"me_only"``, ``"fmi1"``,
    ``"no_md"`` (zip without modelDescription.xml) and ``"not_zip"``."""
    import fmpy

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    root = tmp_path_factory.mktemp("thirdparty")
    lib = root / "MassSpring.so"
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(
        [cc, "-O2", "-fPIC", "-shared", f"-I{headers}", str(THIRDPARTY / "mass_spring.c"),
         "-o", str(lib)],
        check=True, capture_output=True,
    )
    md = (THIRDPARTY / "modelDescription.xml").read_text()
    binary = f"binaries/{fmpy.platform}/MassSpring.so"
    out = {
        "ok": _zip({"modelDescription.xml": md.encode(), binary: lib}, root / "MassSpring.fmu"),
        "me_only": _zip(
            {"modelDescription.xml": md.replace(
                'CoSimulation modelIdentifier="MassSpring" '
                'canHandleVariableCommunicationStepSize="true"',
                'ModelExchange modelIdentifier="MassSpring"').encode(),
             binary: lib},
            root / "MassSpringME.fmu",
        ),
        "fmi1": _zip(
            {"modelDescription.xml": (
                b'<?xml version="1.0" encoding="UTF-8"?>\n'
                b'<fmiModelDescription fmiVersion="1.0" modelName="Old" modelIdentifier="Old" '
                b'guid="{0}" numberOfContinuousStates="0" numberOfEventIndicators="0">'
                b'<ModelVariables/></fmiModelDescription>\n')},
            root / "Old.fmu",
        ),
        "no_md": _zip({"resources/readme.txt": b"nothing here"}, root / "Empty.fmu"),
    }
    not_zip = root / "NotAZip.fmu"
    not_zip.write_text("this is not a zip archive")
    out["not_zip"] = not_zip
    return out
