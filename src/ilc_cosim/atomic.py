"""Atomic file output: write to a temporary file next to the target, then rename.

A crash or an exception at any moment leaves either the previous complete file or the
new one, never a torn file. An exception leaves no temporary file behind; a process that
is killed does (``.<name>.<pid>.<random>.tmp``), and the next atomic write of the same
file removes the temporary files of writers whose process is gone.
"""

from __future__ import annotations

import glob
import os
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["atomic_path", "atomic_write_text", "atomic_write_bytes", "file_mode", "dir_mode",
           "pid_alive", "remove_stale_temp_files", "remove_stale_dirs", "owned_temp_prefix"]

#: temp files without a pid in their name (written by older versions) are stale after this
_LEGACY_STALE_S = 3600.0


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def file_mode() -> int:
    """Permissions of a new regular file under the current umask (0666 less the umask)."""
    return 0o666 & ~_umask()


def dir_mode() -> int:
    """Permissions of a new directory under the current umask (0777 less the umask)."""
    return 0o777 & ~_umask()


def pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists (one of another user counts as alive)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def remove_stale_temp_files(target: str | os.PathLike[str]) -> list[Path]:
    """Delete the temporary files of ``target`` left by killed writers.

    A temp file ``.<name>.<pid>.<random>.tmp`` is stale when process ``pid`` is gone; one
    without a pid (older versions) when it is older than an hour.

    Returns
    -------
    list of Path
        The files removed.
    """
    target = Path(target)
    prefix = f".{target.name}."
    removed = []
    try:
        candidates = list(target.parent.glob(f"{glob.escape(prefix)}*.tmp"))
    except OSError:
        return removed
    for path in candidates:
        middle = path.name[len(prefix):-len(".tmp")]
        pid, _, rest = middle.partition(".")
        try:
            if pid.isdigit() and rest:
                stale = not pid_alive(int(pid))
            else:
                stale = time.time() - path.stat().st_mtime > _LEGACY_STALE_S
            if stale:
                path.unlink()
                removed.append(path)
        except OSError:
            continue
    return removed


@contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it onto ``path``.

    The temporary file gets the usual permissions (not mkstemp's 0600). On an exception
    the temporary file is removed and ``path`` is untouched. Temporary files of ``path``
    left by killed writers are removed first (:func:`remove_stale_temp_files`).
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temp_files(target)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.{os.getpid()}.",
                               suffix=".tmp")
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, file_mode())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8, newlines as given) to ``path`` atomically."""
    with atomic_path(path) as tmp, tmp.open("w", encoding="utf-8", newline="") as fh:
        fh.write(text)


def owned_temp_prefix(prefix: str) -> str:
    """``prefix`` followed by this process's pid: ``ilc_fmu_`` -> ``ilc_fmu_1234_``; the
    temporary folders so named are found by :func:`remove_stale_dirs` once it is gone."""
    return f"{prefix}{os.getpid()}_"


def remove_stale_dirs(prefix: str, root: str | os.PathLike[str] | None = None) -> list[Path]:
    """Delete the temporary folders ``<root>/<prefix><pid>_*`` whose owner ``pid`` is gone.

    ``root`` defaults to the temporary directory. Folders named without a pid (older
    versions) are removed once older than an hour.

    Returns
    -------
    list of Path
        The folders removed.
    """
    import shutil

    root = Path(root or tempfile.gettempdir())
    removed = []
    try:
        candidates = list(root.glob(f"{glob.escape(prefix)}*"))
    except OSError:
        return removed
    for path in candidates:
        pid, sep, _ = path.name[len(prefix):].partition("_")
        try:
            if not path.is_dir() or path.is_symlink():
                continue
            if pid.isdigit() and sep:
                stale = not pid_alive(int(pid))
            else:
                stale = time.time() - path.stat().st_mtime > _LEGACY_STALE_S
        except OSError:
            continue
        if stale:
            shutil.rmtree(path, ignore_errors=True)
            removed.append(path)
    return removed
