"""Compile FMU sources with the system C compiler and zip an FMU directory atomically."""

from __future__ import annotations

import os
import shutil
import subprocess
import zipfile
from collections.abc import Sequence
from pathlib import Path

from ilc_cosim.atomic import atomic_path
from ilc_cosim.exceptions import BuildError

__all__ = ["find_compiler", "compile_shared_library", "zip_directory", "platform_dir"]

#: Flags for the FMU's shared library. ``-ffp-contract=off`` keeps the compiler from
#: fusing multiply-adds, so the C arithmetic matches CasADi's evaluation bit for bit.
CFLAGS: tuple[str, ...] = (
    "-O3", "-fPIC", "-shared", "-std=c99", "-fvisibility=hidden", "-ffp-contract=off",
)


def find_compiler(compiler: str | None = None) -> str:
    """The C compiler to use: ``compiler``, else ``$CC``, else ``cc``, else ``gcc``.

    Raises
    ------
    BuildError
        If no compiler is found.
    """
    candidates = [compiler] if compiler else [os.environ.get("CC"), "cc", "gcc"]
    for cand in candidates:
        if cand and shutil.which(cand):
            return str(shutil.which(cand))
    raise BuildError(
        f"no C compiler found (tried {', '.join(c for c in candidates if c)}); "
        "install gcc or pass compiler=..."
    )


def platform_dir(fmi_version: int) -> str:
    """Name of the ``binaries/`` sub-directory for this machine.

    FMI 2.0 uses ``<os><bits>`` (``linux64``); FMI 3.0 uses the platform tuple
    ``<arch>-<os>`` (``x86_64-linux``).
    """
    import fmpy

    return fmpy.platform if fmi_version == 2 else fmpy.platform_tuple


def compile_shared_library(
    sources: Sequence[Path], include_dir: Path, output: Path, compiler: str | None = None
) -> None:
    """Compile ``sources`` into the shared library ``output``.

    Raises
    ------
    BuildError
        If the compiler fails; the message holds the command and its output.
    """
    cc = find_compiler(compiler)
    output.parent.mkdir(parents=True, exist_ok=True)
    cmd = [cc, *CFLAGS, f"-I{include_dir}", *map(str, sources), "-o", str(output), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise BuildError(
            f"compiling {output.name} failed (exit {proc.returncode}):\n  {' '.join(cmd)}\n"
            f"{proc.stderr.strip()}"
        )


def zip_directory(directory: Path, out_path: Path) -> Path:
    """Zip the contents of ``directory`` into ``out_path`` atomically.

    The archive is written to a temporary file next to ``out_path`` and renamed, so
    a crash never leaves a torn FMU.
    """
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out_path) as tmp_name, zipfile.ZipFile(
        tmp_name, "w", compression=zipfile.ZIP_DEFLATED
    ) as zf:
        for path in sorted(directory.rglob("*")):
            if path.is_file():
                zf.write(path, path.relative_to(directory).as_posix())
    return out_path
