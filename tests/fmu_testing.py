"""Helpers for tests that build small hand-written C FMUs: compile against fmpy's FMI
headers, and zip an FMU archive."""

from __future__ import annotations

import re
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


_TYPEDEF = re.compile(r"typedef\s+(\w+)\s*\*?\s*(fmi[23]\w+)TYPE\s*\(([^;]*?)\)\s*;", re.S)
_DEFINED = re.compile(r"^[A-Za-z][\w\s\*]*?\b(fmi[23][A-Z]\w*)\s*\(", re.M)


def with_fmi_stubs(source: Path, out: Path, fmi_version: int) -> Path:
    """Copy the C ``source`` to ``out`` with an error-returning definition appended for
    every FMI function it does not define (fmpy binds all of them on load)."""
    import fmpy

    header = Path(fmpy.__file__).parent / "c-code" / f"fmi{fmi_version}FunctionTypes.h"
    text = re.sub(r"/\*.*?\*/", "", header.read_text(), flags=re.S)
    code = source.read_text()
    defined = set(_DEFINED.findall(code)) | set(re.findall(r"STUB\((fmi[23]\w+)", code))
    status = f"fmi{fmi_version}Status"
    stubs = ["\n/* generated stubs: unsupported */"]
    for restype, name, params in _TYPEDEF.findall(text):
        if name in defined:
            continue
        body = {status: f"return ({status})3;", "void": "return;"}.get(restype, "return NULL;")
        stubs.append(f"{restype} {name}({' '.join(params.split())}) {{ {body} }}")
    out.write_text(code + "\n".join(stubs) + "\n")
    return out


def build_test_fmu(source_dir: Path, identifier: str, out: Path, fmi_version: int,
                   md_text: str | None = None) -> Path:
    """Compile ``source_dir/<c file>`` (stubs added) and zip it with its
    ``modelDescription.xml`` (or ``md_text``) into ``out``."""
    import fmpy

    (c_file,) = source_dir.glob("*.c")
    work = out.parent / f"{out.stem}_build"
    work.mkdir(parents=True, exist_ok=True)
    src = with_fmi_stubs(c_file, work / c_file.name, fmi_version)
    lib = compile_fmu_library(src, work / f"{identifier}.so")
    md = md_text if md_text is not None else (source_dir / "modelDescription.xml").read_text()
    member = (binary_member(identifier) if fmi_version == 2
              else f"binaries/{fmpy.platform_tuple}/{identifier}.so")
    return zip_fmu({"modelDescription.xml": md.encode(), member: lib}, out)
