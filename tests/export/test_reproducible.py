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
def test_two_builds_are_byte_identical(build_robot3r_fmu, tmp_path: Path,
                                       fmi_version: int) -> None:
    """The session's build (another temporary directory, earlier) and a new one."""
    a = build_robot3r_fmu(fmi_version)
    b = export_fmu(load_builtin_model("robot3r"), tmp_path / "b" / "R.fmu",
                   fmi_version=fmi_version)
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


def test_a_different_option_gives_a_different_fmu(build_robot3r_fmu) -> None:
    a, b = build_robot3r_fmu(2, 1), build_robot3r_fmu(2, 2)
    assert hashlib.sha256(a.read_bytes()).digest() != hashlib.sha256(b.read_bytes()).digest()
