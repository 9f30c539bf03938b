"""Pre-flight checks of a run: will its results fit, and can they be written?

:func:`estimate_run_size` is the size model of the streamed run store
(:mod:`ilc_cosim.results.run_store`): the master keeps a few trials' buffers in memory
whatever the number of iterations, and ``run.h5`` receives the signals of the trials the
``[output] store`` policy keeps (uncompressed float64).
:func:`check_run_resources` compares the estimate with the free memory and disk space and
checks that the output folders are writable, before anything runs.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ilc_cosim.config import ExperimentConfig
from ilc_cosim.exceptions import ConfigError, OutputError

__all__ = ["RunSize", "estimate_run_size", "check_run_resources", "check_writable",
           "available_memory", "format_bytes"]

_FIELDS = 7  # y, u, u_ff, e, de, kp, kd per trial (run_store.SIGNAL_FIELDS)
_CSV_ROW = 80  # bytes of one metrics.csv / inputs.csv row (name, numbers as repr)
_SLACK = 1 << 20  # run.json, zip headers, the report's own files are checked separately


@dataclass(frozen=True)
class RunSize:
    """Worst-case size of a run (every law runs all ``iterations`` trials).

    Attributes
    ----------
    samples : int
        Samples per trial.
    trials : int
        Trials of all laws.
    memory : int
        Peak memory of the signals, bytes: the trial runner's buffers, the last trial, the
        next input and the time grid (flat in the number of iterations).
    disk : int
        Bytes written to the run directory: the signals of the kept trials in ``run.h5``,
        the metric rows, the CSV tables.
    """

    samples: int
    trials: int
    memory: int
    disk: int

    def describe(self) -> str:
        """One phrase, e.g. ``"60 trials of 10001 samples: 250 MB of memory, 126 MB of disk"``."""
        return (f"{self.trials} trials of {self.samples} samples: about "
                f"{format_bytes(self.memory)} of memory and {format_bytes(self.disk)} of disk")


def format_bytes(n: float) -> str:
    """``n`` bytes in kB / MB / GB / TB (powers of 1000)."""
    for unit in ("B", "kB", "MB", "GB"):
        if abs(n) < 1000:
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n:.1f} TB"


def estimate_run_size(cfg: ExperimentConfig) -> RunSize:
    """The worst-case memory and disk use of running ``cfg`` with the streamed run store.

    Per trial the master keeps ``y`` (all outputs read) and six arrays of the tracked
    signals (``u, u_ff, e, de, kp, kd``), float64, ``N + 1`` rows each.
    """
    samples = round(cfg.trial.duration / cfg.trial.step) + 1
    n = len(cfg.plant.outputs)
    ny = len(cfg.plant.output_order)
    n_ref = n + len(cfg.plant.monitor)
    trials = cfg.iterations * len(cfg.laws)
    per_trial = samples * (ny + (_FIELDS - 1) * n) * 8
    grid = samples * (1 + 2 * n_ref) * 8  # t, r, rd
    per_law = sum(cfg.output.keeps(k, last=k == cfg.iterations)
                  for k in range(1, cfg.iterations + 1))
    kept = len(cfg.laws) * per_law * per_trial
    memory = grid + 4 * per_trial  # runner buffers, last trial, its copy, next input
    rows = trials * (n_ref + n)
    disk = kept + grid + rows * _CSV_ROW + _SLACK
    return RunSize(samples=samples, trials=trials, memory=memory, disk=disk)


def available_memory() -> int | None:
    """Memory this process may still use, bytes: ``MemAvailable`` of ``/proc/meminfo``,
    lowered by a cgroup limit if there is one; None where it cannot be read."""
    avail = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                avail = int(line.split()[1]) * 1024
                break
    except (OSError, ValueError, IndexError):
        return None
    for limit_file, usage_file in (("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
                                   ("/sys/fs/cgroup/memory/memory.limit_in_bytes",
                                    "/sys/fs/cgroup/memory/memory.usage_in_bytes")):
        try:
            limit = Path(limit_file).read_text().strip()
            used = int(Path(usage_file).read_text().strip())
        except (OSError, ValueError):
            continue
        if limit.isdigit() and int(limit) < (1 << 60):
            room = max(int(limit) - used, 0)
            avail = room if avail is None else min(avail, room)
    return avail


def _existing_ancestor(path: Path) -> Path:
    path = path.absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def check_writable(folder: str | Path, what: str = "output folder") -> Path:
    """Check, by creating and removing a probe directory, that ``folder`` (or, if it does
    not exist yet, its nearest existing ancestor, where it would be created) is writable.

    Returns
    -------
    Path
        The folder probed.

    Raises
    ------
    OutputError
        Naming the folder, if it is not a writable directory.
    """
    folder = Path(folder)
    probe_at = _existing_ancestor(folder)
    if not probe_at.is_dir():
        raise OutputError(f"{probe_at}: is not a directory; the {what} {folder} cannot be "
                          "created there")
    try:
        os.rmdir(tempfile.mkdtemp(dir=probe_at, prefix=".ilc-write-probe-"))
    except OSError as exc:
        raise OutputError(f"{probe_at}: not writable ({exc.strerror}); the {what} {folder} "
                          "cannot be written there: choose another folder") from None
    return probe_at


def check_run_resources(cfg: ExperimentConfig, out: str | Path,
                        extra_dirs: tuple[str | Path, ...] = ()) -> RunSize:
    """Refuse a run whose results cannot be kept or written, before it starts.

    Checks that ``out`` (the run directory; its parent holds the staging directory) and
    every folder of ``extra_dirs`` (the report directory) are writable, that the estimate
    of :func:`estimate_run_size` fits in the free disk space of ``out``'s file system and
    in the available memory.

    Returns
    -------
    RunSize
        The estimate.

    Raises
    ------
    OutputError
        Naming the folder (and the estimate, for a lack of disk space).
    ConfigError
        If the estimate exceeds the available memory.
    """
    out = Path(out)
    size = estimate_run_size(cfg)
    probe_at = check_writable(out.parent, "run directory's parent")
    for folder in extra_dirs:
        check_writable(folder, "report directory")
    avail = available_memory()
    if avail is not None and size.memory > avail:
        raise ConfigError(
            f"{cfg.source}: the run needs about {format_bytes(size.memory)} of memory "
            f"({size.describe()}), but {format_bytes(avail)} are available; shorten the "
            "trial (trial.duration / trial.step) or use fewer iterations")
    free = shutil.disk_usage(probe_at).free
    if size.disk > free:
        raise OutputError(
            f"{out}: the run needs about {format_bytes(size.disk)} of disk "
            f"({size.describe()}), but {probe_at} has {format_bytes(free)} free; shorten "
            "the trial, use fewer iterations or choose another --out")
    return size
