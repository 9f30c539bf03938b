"""The same model, parameters and compiler give a byte-identical FMU, so the sha256 in
run.json identifies the model."""

from __future__ import annotations

import hashlib
import subprocess
import zipfile
from pathlib import Path

import pytest

from ilc_cosim.export import export_fmu
from ilc_cosim.export.build import ZIP_DATE
from ilc_cosim.model import load_builtin_model


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_two_builds_are_byte_identical(tmp_path: Path, fmi_version: int) -> None:
    model = load_builtin_model("robot3r")
    a = export_fmu(model, tmp_path / "a" / "R.fmu", fmi_version=fmi_version)
    b = export_fmu(model, tmp_path / "b" / "R.fmu", fmi_version=fmi_version)
    assert a.read_bytes() == b.read_bytes()
    with zipfile.ZipFile(a) as zf:
        infos = zf.infolist()
        names = [i.filename for i in infos]
        assert names == sorted(names)
        assert {i.date_time for i in infos} == {ZIP_DATE}
        lib = next(i for i in names if i.endswith(".so"))
        binary = zf.read(lib)
    # no build directory (a random temp name) inside the binary, and no debug info
    strings = subprocess.run(["strings", "-a"], input=binary, capture_output=True,
                             check=False).stdout
    if strings:
        assert b"ilc_fmu_" not in strings and b"/tmp" not in strings
    assert b".debug_info" not in binary


def test_a_different_parameter_default_gives_a_different_fmu(tmp_path: Path) -> None:
    model = load_builtin_model("robot3r")
    a = export_fmu(model, tmp_path / "a.fmu", n_substeps=1)
    b = export_fmu(model, tmp_path / "b.fmu", n_substeps=2)
    assert hashlib.sha256(a.read_bytes()).digest() != hashlib.sha256(b.read_bytes()).digest()
