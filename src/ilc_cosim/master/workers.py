"""Helpers for the worker processes the project starts (isolated FMU workers, sweep pool
workers): they die with their parent, and they may be given a memory limit.

A worker calls :func:`watch_parent` first thing: a daemon thread polls the parent pid and,
once the parent is gone (killed with SIGKILL, say), removes the worker's temporary folder
and ends the worker with ``os._exit``. The thread runs even while the main thread is
inside a hung FMU call (ctypes releases the GIL during foreign calls). On Linux the
worker also asks the kernel for SIGKILL on its parent's death (``PR_SET_PDEATHSIG``) when
it has no folder to clean up.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import sys
import threading
from pathlib import Path

__all__ = ["watch_parent", "limit_memory", "WATCH_INTERVAL"]

#: seconds between two looks at the parent pid
WATCH_INTERVAL = 0.2
_PR_SET_PDEATHSIG = 1


def _pdeathsig(sig: int) -> bool:
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, sig, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def watch_parent(cleanup: str | Path | None = None, *, parent: int | None = None) -> None:
    """End this process when its parent ``parent`` (default: the current parent) dies.

    Parameters
    ----------
    cleanup : path-like or None
        A folder to delete before exiting (the worker's temporary folder). Without one,
        the kernel's parent-death signal (Linux) is requested as well.
    parent : int or None
        The pid to watch.
    """
    ppid = os.getppid() if parent is None else parent
    if cleanup is None:
        import signal

        _pdeathsig(signal.SIGKILL)
    if os.getppid() != ppid:  # the parent died before we were watching
        _exit_orphan(cleanup)

    def watch() -> None:
        import time

        while True:
            time.sleep(WATCH_INTERVAL)
            if os.getppid() != ppid:
                _exit_orphan(cleanup)

    threading.Thread(target=watch, name="ilc-parent-watch", daemon=True).start()


def _exit_orphan(cleanup: str | Path | None) -> None:
    if cleanup is not None:
        shutil.rmtree(cleanup, ignore_errors=True)
    os._exit(70)  # EX_SOFTWARE: nobody is left to read the exit code


def limit_memory(megabytes: float | None) -> bool:
    """Limit this process's address space to ``megabytes`` MB (``RLIMIT_AS``).

    Beyond it allocations fail: ``malloc`` returns NULL in C code, Python raises
    :class:`MemoryError`. None: no limit. Returns whether the limit was set (not on
    systems without :mod:`resource`).
    """
    if megabytes is None:
        return False
    try:
        import resource
    except ImportError:  # pragma: no cover - not on POSIX
        return False
    limit = int(megabytes * 1024 * 1024)
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    return True
