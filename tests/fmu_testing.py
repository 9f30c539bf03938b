"""Helpers for tests that build small hand-written C FMUs: compile against fmpy's FMI
headers, and zip an FMU archive."""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import pytest


def compile_fmu_library(source: Path, out: Path, *, opt: str = "-O2") -> Path:
    """Compile the FMU C ``source`` into the shared library ``out`` (skips without cc)."""
    import fmpy

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([cc, opt, "-fPIC", "-shared", f"-I{headers}", str(source), "-o", str(out)],
                   check=True, capture_output=True)
    return out


def binary_member(model_identifier: str) -> str:
    """Archive path of the FMI 2.0 binary for this platform."""
    import fmpy

    return f"binaries/{fmpy.platform}/{model_identifier}.so"


def zip_fmu(files: dict[str, Path | bytes], out: Path) -> Path:
    """Write an FMU archive ``out`` from ``{member name: file or bytes}``."""
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, content in files.items():
            if isinstance(content, Path):
                zf.write(content, name)
            else:
                zf.writestr(name, content)
    return out
