"""Compile FMU sources with the system C compiler and zip an FMU directory atomically.

Builds are reproducible: the same sources, flags and compiler give a byte-identical
shared library (no debug information, the build directory mapped to ``.`` by
``-ffile-prefix-map``) and a byte-identical archive (members in sorted order, fixed
timestamps and permissions, fixed compression level).
"""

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


#: Timestamp of every member of a generated FMU (the earliest a zip file can hold).
ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def compile_shared_library(
    sources: Sequence[Path], include_dir: Path, output: Path, compiler: str | None = None,
    *, build_root: Path | None = None,
) -> None:
    """Compile ``sources`` into the shared library ``output``.

    ``build_root``: the temporary directory holding the sources; its path is mapped to
    ``.`` in anything the compiler records (``__FILE__``), so it never reaches the binary.

    Raises
    ------
    BuildError
        If the compiler fails; the message holds the command and its output.
    """
    cc = find_compiler(compiler)
    output.parent.mkdir(parents=True, exist_ok=True)
    remap = [f"-ffile-prefix-map={build_root}=."] if build_root is not None else []
    cmd = [cc, *CFLAGS, *remap, f"-I{include_dir}", *map(str, sources), "-o", str(output),
           "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise BuildError(
            f"compiling {output.name} failed (exit {proc.returncode}):\n  {' '.join(cmd)}\n"
            f"{proc.stderr.strip()}"
        )


def zip_directory(directory: Path, out_path: Path) -> Path:
    """Zip the contents of ``directory`` into ``out_path`` atomically and reproducibly.

    Members are stored in sorted order with the timestamp :data:`ZIP_DATE` and mode
    0644, deflated at level 9, so the same files give the same bytes. The archive is
    written to a temporary file next to ``out_path`` and renamed, so a crash never
    leaves a torn FMU.
    """
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    files = sorted((p.relative_to(directory).as_posix(), p) for p in directory.rglob("*")
                   if p.is_file())
    with atomic_path(out_path) as tmp_name, zipfile.ZipFile(tmp_name, "w") as zf:
        for name, path in files:
            info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.create_system = 3  # unix, so the mode below is read
            info.external_attr = 0o644 << 16
            zf.writestr(info, path.read_bytes(), compresslevel=9)
    return out_path
