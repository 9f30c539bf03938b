"""Safe inspection and extraction of FMU archives (hostile zip files, hostile XML).

An FMU is a zip archive. Before anything of it is extracted or loaded, the archive and
its ``modelDescription.xml`` are checked against the limits below; a violation is an
:class:`~ilc_cosim.exceptions.FmuError` that names the file and the limit. Extraction
then writes regular files only, each inside the extraction folder, never more bytes
than the archive declares.

Limits (module constants, the defaults of :class:`ArchiveLimits`):

``MAX_MEMBERS`` = 10,000
    Members of the archive.
``MAX_TOTAL_SIZE`` = 2 GiB
    Sum of the declared uncompressed sizes of all members, bytes.
``MAX_RATIO`` = 200, applied to members above ``RATIO_MIN_SIZE`` = 1 MiB
    Uncompressed / compressed size of one member (a zip bomb compresses ~1000:1; shared
    libraries and XML compress 3-20:1), and of the whole archive (declared uncompressed
    total / size of the archive file) once the total exceeds ``RATIO_MIN_SIZE``: a bomb
    split into many members each just under the per-member threshold is refused too.
``MAX_DEPTH`` = 32
    Path components of a member name.
``MAX_MODEL_DESCRIPTION_SIZE`` = 50 MB
    Uncompressed size of ``modelDescription.xml``.
``MAX_VARIABLES`` = 1,000,000
    Model variables declared in ``modelDescription.xml``.
``MAX_ARRAY_SIZE`` = 1,000,000
    Elements of one FMI 3 array variable (product of its ``<Dimension>`` sizes).

Members that are encrypted (flag bit 0) or use a compression method other than
stored, deflate, bzip2 or LZMA are refused by name (they cannot be read without a
password, or at all). Member names that are absolute, contain ``..``, a drive letter or
a NUL, are symbolic links, or occur twice are refused whatever the limits. A
``modelDescription.xml`` with a DTD (``<!DOCTYPE`` / ``<!ENTITY``: entity-expansion
bombs) is refused.
"""

from __future__ import annotations

import shutil
import stat
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from xml.etree import ElementTree

from ilc_cosim.atomic import owned_temp_prefix, remove_stale_dirs
from ilc_cosim.exceptions import FmuError

__all__ = [
    "ArchiveLimits",
    "check_archive",
    "check_model_description",
    "read_model_description_xml",
    "safe_extract",
    "MAX_MEMBERS",
    "MAX_TOTAL_SIZE",
    "MAX_RATIO",
    "RATIO_MIN_SIZE",
    "MAX_DEPTH",
    "MAX_MODEL_DESCRIPTION_SIZE",
    "MAX_VARIABLES",
    "MAX_ARRAY_SIZE",
]

MAX_MEMBERS = 10_000
MAX_TOTAL_SIZE = 2 * 1024**3
MAX_RATIO = 200.0
RATIO_MIN_SIZE = 1024**2
MAX_DEPTH = 32
MAX_MODEL_DESCRIPTION_SIZE = 50_000_000
MAX_VARIABLES = 1_000_000
MAX_ARRAY_SIZE = 1_000_000

_CHUNK = 1 << 20
#: compression methods zipfile can read (0 stored, 8 deflate, 12 bzip2, 14 LZMA)
_METHODS = {zipfile.ZIP_STORED: "stored", zipfile.ZIP_DEFLATED: "deflate",
            zipfile.ZIP_BZIP2: "bzip2", zipfile.ZIP_LZMA: "LZMA"}


@dataclass(frozen=True)
class ArchiveLimits:
    """Limits applied to an FMU archive before extraction (defaults: the module constants).

    Parameters
    ----------
    max_members : int
        Members of the archive.
    max_total_size : int
        Sum of the uncompressed member sizes, bytes.
    max_ratio : float
        Uncompressed / compressed size of a member larger than ``ratio_min_size``, and of
        the whole archive (total / archive file size) when the total exceeds it.
    ratio_min_size : int
        Members up to this uncompressed size (bytes) are exempt from ``max_ratio``.
    max_depth : int
        Path components of a member name.
    max_model_description_size : int
        Uncompressed size of ``modelDescription.xml``, bytes.
    max_variables : int
        Model variables in ``modelDescription.xml``.
    max_array_size : int
        Elements of one FMI 3 array variable.
    """

    max_members: int = MAX_MEMBERS
    max_total_size: int = MAX_TOTAL_SIZE
    max_ratio: float = MAX_RATIO
    ratio_min_size: int = RATIO_MIN_SIZE
    max_depth: int = MAX_DEPTH
    max_model_description_size: int = MAX_MODEL_DESCRIPTION_SIZE
    max_variables: int = MAX_VARIABLES
    max_array_size: int = MAX_ARRAY_SIZE


_DEFAULT = ArchiveLimits()


def _member_parts(path: Path, info: zipfile.ZipInfo, limits: ArchiveLimits) -> tuple[str, ...]:
    name = info.filename
    if "\x00" in name:
        raise FmuError(f"{path}: archive member {name!r} has a NUL in its name; refused")
    norm = name.replace("\\", "/")
    if norm.startswith("/") or (len(norm) > 1 and norm[1] == ":"):
        raise FmuError(f"{path}: archive member {name!r} is an absolute path; refused "
                       "(it would be written outside the extraction folder)")
    parts = tuple(p for p in PurePosixPath(norm).parts if p not in ("", "."))
    if ".." in parts:
        raise FmuError(f"{path}: archive member {name!r} contains '..'; refused "
                       "(it would be written outside the extraction folder)")
    if info.flag_bits & 0x1:
        raise FmuError(f"{path}: archive member {name!r} is encrypted; refused (an FMU "
                       "must be readable without a password)")
    if info.compress_type not in _METHODS:
        raise FmuError(f"{path}: archive member {name!r} uses compression method "
                       f"{info.compress_type}; refused (expected one of "
                       f"{', '.join(f'{k} {v}' for k, v in _METHODS.items())})")
    if stat.S_ISLNK(info.external_attr >> 16):
        raise FmuError(f"{path}: archive member {name!r} is a symbolic link; refused "
                       "(it could point outside the extraction folder)")
    if len(parts) > limits.max_depth:
        raise FmuError(f"{path}: archive member {name[:80]!r}... is nested {len(parts)} levels "
                       f"deep; the limit is {limits.max_depth}")
    return parts


def check_archive(
    path: str | Path, limits: ArchiveLimits | None = None
) -> list[tuple[zipfile.ZipInfo, tuple[str, ...]]]:
    """Check every member of the FMU archive ``path`` without extracting anything.

    Returns
    -------
    list of (ZipInfo, tuple of str)
        The members and their normalised path components.

    Raises
    ------
    FmuError
        If the file is not a zip archive or breaks a limit (see the module docstring).
    """
    path = Path(path)
    limits = limits or _DEFAULT
    if not path.is_file():
        raise FmuError(f"{path}: no such FMU file")
    if not zipfile.is_zipfile(path):
        raise FmuError(f"{path}: not an FMU (not a zip archive)")
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
    except (zipfile.BadZipFile, OSError, ValueError) as exc:
        raise FmuError(f"{path}: not a readable zip archive: {exc}") from exc
    if len(infos) > limits.max_members:
        raise FmuError(f"{path}: the archive has {len(infos)} members; the limit is "
                       f"{limits.max_members}")
    total = 0
    seen: set[tuple[str, ...]] = set()
    out = []
    for info in infos:
        parts = _member_parts(path, info, limits)
        if parts in seen and not info.is_dir():
            raise FmuError(f"{path}: archive member {info.filename!r} occurs twice; refused")
        seen.add(parts)
        total += info.file_size
        if total > limits.max_total_size:
            raise FmuError(f"{path}: the archive expands to more than {limits.max_total_size} "
                           "bytes (limit on the total uncompressed size); refused")
        if info.file_size > limits.ratio_min_size:
            ratio = info.file_size / max(info.compress_size, 1)
            if ratio > limits.max_ratio:
                raise FmuError(f"{path}: archive member {info.filename!r} has a compression "
                               f"ratio of {ratio:.0f}:1 (limit {limits.max_ratio:g}:1): a zip "
                               "bomb? refused")
        out.append((info, parts))
    archive_size = path.stat().st_size
    if total > limits.ratio_min_size:
        ratio = total / max(archive_size, 1)
        if ratio > limits.max_ratio:
            raise FmuError(f"{path}: the archive expands from {archive_size} to {total} bytes, "
                           f"a ratio of {ratio:.0f}:1 over all {len(infos)} members (limit "
                           f"{limits.max_ratio:g}:1): a zip bomb split into members? refused")
    return out


def read_model_description_xml(path: str | Path, limits: ArchiveLimits | None = None) -> bytes:
    """The bytes of ``modelDescription.xml`` of the checked archive ``path``.

    Raises
    ------
    FmuError
        If the archive breaks a limit, has no ``modelDescription.xml`` or it is too large.
    """
    path = Path(path)
    limits = limits or _DEFAULT
    members = check_archive(path, limits)
    md = [info for info, parts in members if parts == ("modelDescription.xml",)]
    if not md:
        raise FmuError(f"{path}: not an FMU (the archive has no modelDescription.xml)")
    if md[0].file_size > limits.max_model_description_size:
        raise FmuError(f"{path}: modelDescription.xml is {md[0].file_size} bytes; the limit is "
                       f"{limits.max_model_description_size}")
    try:
        with zipfile.ZipFile(path) as zf, zf.open(md[0]) as fh:
            data = fh.read(limits.max_model_description_size + 1)
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, RuntimeError,
            NotImplementedError) as exc:
        raise FmuError(f"{path}: cannot read modelDescription.xml: {exc}") from exc
    if len(data) > limits.max_model_description_size:  # pragma: no cover - size is checked
        raise FmuError(f"{path}: modelDescription.xml exceeds "
                       f"{limits.max_model_description_size} bytes")
    return data


def _int(text: str | None) -> int | None:
    try:
        return int(text) if text is not None else None
    except ValueError:
        return None


def check_model_description(
    xml: bytes, path: str | Path, limits: ArchiveLimits | None = None
) -> ElementTree.Element:
    """Parse ``modelDescription.xml`` and check the sizes it declares.

    Returns
    -------
    xml.etree.ElementTree.Element
        The root element.

    Raises
    ------
    FmuError
        If it has a DTD, is not well-formed XML, declares more variables than allowed
        or an FMI 3 array larger than allowed.
    """
    limits = limits or _DEFAULT
    if b"<!DOCTYPE" in xml or b"<!ENTITY" in xml:
        raise FmuError(f"{path}: modelDescription.xml declares a DTD or entities; refused "
                       "(entity-expansion attacks)")
    try:
        root = ElementTree.fromstring(xml)
    except ElementTree.ParseError as exc:
        raise FmuError(f"{path}: modelDescription.xml is not well-formed XML: {exc}") from exc
    mv = root.find("ModelVariables")
    variables = list(mv) if mv is not None else []
    if len(variables) > limits.max_variables:
        raise FmuError(f"{path}: modelDescription.xml declares {len(variables)} variables; "
                       f"the limit is {limits.max_variables}")
    starts = {v.get("valueReference"): _int(v.get("start")) for v in variables}
    for var in variables:
        size = 1
        for dim in var.findall("Dimension"):
            n = _int(dim.get("start"))
            if n is None:
                n = starts.get(dim.get("valueReference"))
            if n is None or n < 0:
                raise FmuError(f"{path}: variable {var.get('name')!r} has a dimension without "
                               "a usable size")
            size *= n
            if size > limits.max_array_size:
                raise FmuError(f"{path}: variable {var.get('name')!r} declares an array of more "
                               f"than {limits.max_array_size} elements (the limit); refused")
    return root


def safe_extract(
    path: str | Path, limits: ArchiveLimits | None = None, *, prefix: str = "ilc_fmu_"
) -> Path:
    """Extract the FMU archive ``path`` into a new temporary directory, safely.

    Every member is checked first (:func:`check_archive`); then only regular files and
    directories are written, each inside the new directory, with at most the declared
    number of bytes. The caller deletes the directory. Its name carries this process's
    pid (``ilc_fmu_<pid>_...``): folders of processes that were killed are removed here
    first.

    Returns
    -------
    Path
        The extraction directory.

    Raises
    ------
    FmuError
        If a check fails or a member cannot be written; nothing is left behind.
    """
    path = Path(path)
    limits = limits or _DEFAULT
    members = check_archive(path, limits)
    remove_stale_dirs(prefix)  # folders of killed processes
    dest = Path(tempfile.mkdtemp(prefix=owned_temp_prefix(prefix)))
    try:
        with zipfile.ZipFile(path) as zf:
            for info, parts in members:
                if not parts:
                    continue
                target = dest.joinpath(*parts)
                if info.is_dir():
                    target.mkdir(parents=True, exist_ok=True)
                    continue
                target.parent.mkdir(parents=True, exist_ok=True)
                left = info.file_size
                with zf.open(info) as src, open(target, "xb") as dst:
                    while True:
                        chunk = src.read(min(_CHUNK, left + 1))
                        if not chunk:
                            break
                        left -= len(chunk)
                        if left < 0:
                            raise FmuError(f"{path}: archive member {info.filename!r} is "
                                           "larger than declared; refused")
                        dst.write(chunk)
    except FmuError:
        shutil.rmtree(dest, ignore_errors=True)
        raise
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, NotImplementedError,
            RuntimeError) as exc:
        shutil.rmtree(dest, ignore_errors=True)
        raise FmuError(f"{path}: cannot extract the archive: {exc}") from exc
    except BaseException:
        shutil.rmtree(dest, ignore_errors=True)
        raise
    return dest
