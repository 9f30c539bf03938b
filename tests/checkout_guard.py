"""The suite's rule that tests never write into the checkout (used by tests/conftest.py):
``git status --porcelain --ignored`` before and after, without Python's and pytest's
caches and the folder the caller named in ``ILC_COSIM_CACHE``. A module of its own, not
in conftest.py: ``from conftest import ...`` finds whichever conftest was imported last."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
_NOT_COUNTED = ("__pycache__", ".pytest_cache")


def _asked_for() -> list[Path]:
    """Folders the caller pointed the project's caches at (writes there are asked for)."""
    return [Path(os.environ[v]).resolve() for v in ("ILC_COSIM_CACHE",)
            if os.environ.get(v)]


def checkout_state(root: Path = REPO) -> dict[str, int] | None:
    """Untracked and ignored entries of ``git status --porcelain --ignored`` in ``root``
    -> mtime (ns) of the path (0 for a folder), without Python's and pytest's caches and
    the folder named by ``ILC_COSIM_CACHE``; None when git is unavailable or ``root`` is
    not a work tree."""
    try:
        out = subprocess.run(["git", "status", "--porcelain", "--ignored"], cwd=root,
                             capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.SubprocessError):
        return None
    if out.returncode != 0:
        return None
    asked = _asked_for()
    state = {}
    for line in out.stdout.splitlines():
        if not line.startswith(("??", "!!")):  # tracked files: a developer may be editing
            continue
        path = line[3:].strip().strip('"')
        if any(part in _NOT_COUNTED for part in Path(path).parts):
            continue
        full = root / path
        resolved = full.resolve()
        if any(resolved == d or d in resolved.parents for d in asked):
            continue
        state[line] = full.stat().st_mtime_ns if full.is_file() else 0
    return state


def checkout_writes(before: dict[str, int], after: dict[str, int]) -> list[str]:
    """Entries of ``after`` that are new, or ignored files rewritten since ``before``."""
    return sorted(k for k, v in after.items() if k not in before or before[k] != v)
