"""Results on disk: the run directory, streamed trial by trial.

A run directory holds:

* ``run.h5`` — the signal store (:mod:`ilc_cosim.results.h5store`): metrics of every
  trial, full signals of the trials ``[output] store`` keeps, the input of the next trial;
  appended as each trial ends;
* ``metrics.csv`` — tidy: ``law, iteration, signal, max_abs_error, rms_error``;
* ``inputs.csv`` — ``law, iteration, input, peak_abs, start_abs, rms``;
* ``run.json`` — the experiment (enough to resume it), names of every signal, verdicts,
  package versions, plant identity (FMU checksum), warnings, status and dates;
* ``run.lock`` — held (``flock``) by the process writing the run.

**How a crash leaves it.** ``run.json`` is written (atomically) before the first trial,
with ``"status": "running"``, and rewritten when a law ends or a warning is raised;
every trial is committed to ``run.h5`` as it ends. A writer killed at any moment leaves
every complete trial readable (``load_run`` reads the metrics from ``run.h5`` when the
tables were not written yet) and the run resumable (:func:`resume_run`,
``ilc-cosim run --resume DIR``); ``metrics.csv`` and ``inputs.csv`` are written when the
run ends. ``overwrite=True`` deletes the previous run when the new one starts.
:func:`save_run` (a result kept in memory) still writes a whole directory next to its
destination and renames it into place.
"""

from __future__ import annotations

import ctypes
import dataclasses
import fcntl
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from ilc_cosim.atomic import atomic_write_text, dir_mode, file_mode
from ilc_cosim.config import ExperimentConfig, parse_experiment
from ilc_cosim.exceptions import ConfigError, OutputError
from ilc_cosim.master.experiment import ExperimentResult, Verdict, run_experiment
from ilc_cosim.master.metrics import TrialMetrics
from ilc_cosim.master.sink import LawProgress, RunHeader
from ilc_cosim.master.trial import TrialResult
from ilc_cosim.results import h5store
from ilc_cosim.results.run_data import RunData, load_run
from ilc_cosim.results.run_files import (
    RUN_FORMAT,
    inputs_csv,
    metrics_csv,
    now,
    package_versions,
    run_json,
)

__all__ = ["RunStore", "record_run", "resume_run", "save_run", "load_run", "RunData",
           "check_run_target", "package_versions", "is_being_written"]

_LOCK = "run.lock"
#: What a run directory holds before its first run.json: nothing of value (no trial yet)
_STARTING = {_LOCK, h5store.STORE_FILE, f".{h5store.STORE_FILE}.tmp"}


def _lock(directory: Path) -> int:
    fd = os.open(directory / _LOCK, os.O_RDWR | os.O_CREAT, file_mode())
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise ConfigError(f"{directory}: another process is writing this run") from None
    return fd


def is_being_written(directory: str | Path) -> bool:
    """Whether a live process holds the run directory's lock."""
    path = Path(directory) / _LOCK
    if not path.is_file():
        return False
    fd = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        return False
    except BlockingIOError:
        return True
    finally:
        os.close(fd)


def _read_info(directory: Path) -> dict:
    try:
        info = json.loads((directory / "run.json").read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{directory}: not a run directory (run.json: {exc})") from None
    if not isinstance(info, dict) or info.get("format") != RUN_FORMAT:
        raise ConfigError(f"{directory}/run.json: expected format {RUN_FORMAT!r}")
    return info


class RunStore:
    """A trial sink (:class:`~ilc_cosim.master.sink.TrialSink`) that streams a run into
    the run directory ``directory`` (see the module docstring for what it holds).

    Parameters
    ----------
    directory : path-like
    overwrite : bool
        Replace a previous run directory (only a run directory or an empty one).
    resume : bool
        Continue the run in ``directory``: :meth:`experiment` and :meth:`progress` say
        what to run; trials already complete are kept.

    Use as a context manager around the run: on leaving, the store is closed, and the
    tables are written if every law ended (``"status": "complete"``), else run.json says
    ``"interrupted"``. ``write_seconds`` is the time spent writing trials.

    Raises
    ------
    ConfigError
        If ``directory`` holds a run (without ``overwrite``/``resume``), something that
        is not a run, or a run another process is writing.
    """

    def __init__(self, directory: str | os.PathLike, *, overwrite: bool = False,
                 resume: bool = False) -> None:
        self.path = Path(directory).resolve()
        self.write_seconds = 0.0
        self._writer: h5store.StoreWriter | None = None
        self._header: RunHeader | None = None
        self._verdicts: dict[str, Verdict] = {}
        self._warnings: list[str] = []
        self._created: str | None = None
        self._resumed: list[str] = []
        self._progress: dict[str, LawProgress] | None = None
        self._old: dict | None = None
        if resume:
            self._old = _read_info(self.path)
            self._fd = _lock(self.path)
            self._created = self._old.get("created")
            self._resumed = [*self._old.get("resumed", []), now()]
            self._warnings = list(self._old.get("warnings", []))
            return
        check_run_target(self.path, overwrite=overwrite)
        if self.path.exists() and any(self.path.iterdir()):
            _clear_run(self.path)
        self.path.mkdir(parents=True, exist_ok=True)
        self._fd = _lock(self.path)

    # -- resuming -----------------------------------------------------------------------

    def experiment(self) -> ExperimentConfig:
        """The experiment of the run being resumed (from ``run.json``)."""
        if self._old is None:
            raise ConfigError(f"{self.path}: not opened with resume=True")
        try:
            return parse_experiment(self._old["experiment"], str(self.path / "run.json"))
        except KeyError:
            raise ConfigError(f"{self.path}/run.json: has no experiment to resume") from None

    def progress(self, cfg: ExperimentConfig) -> dict[str, LawProgress]:
        """Where each law stopped (complete trials only), to continue ``cfg``."""
        names = self._old["signals"]
        refs, inputs = names["reference_names"], names["inputs"]
        n = len(names["tracked"])
        out = {}
        with h5store.open_store(self.path / h5store.STORE_FILE) as f:
            for law in cfg.laws:
                a, notes, nxt, verdict = h5store.read_progress(f, law.name)
                metrics = tuple(
                    _metrics(i + 1, a, j_row=i, refs=refs, inputs=inputs, n=n, note=notes[i])
                    for i in range(len(notes)))
                if metrics and nxt is None and verdict is None:
                    raise ConfigError(f"{self.path}: law {law.name!r} cannot be resumed "
                                      "(the run was saved from memory, with no next input)")
                if len(metrics) > cfg.iterations:
                    raise ConfigError(
                        f"--iterations {cfg.iterations}: law {law.name!r} already has "
                        f"{len(metrics)} trials; give a total of at least {len(metrics)}")
                out[law.name] = LawProgress(metrics, nxt,
                                            Verdict(**verdict) if verdict else None)
        self._progress = out
        return out

    # -- the sink -----------------------------------------------------------------------

    def begin(self, header: RunHeader) -> None:
        """Create ``run.h5`` and the provisional ``run.json`` (or reopen them to resume)."""
        self._header = header
        store = self.path / h5store.STORE_FILE
        if self._old is None:
            layout = h5store.StoreLayout(
                tuple(law.name for law in header.config.laws), header.output_names,
                tuple(header.config.plant.inputs), header.reference_names)
            self._writer = h5store.StoreWriter.create(store, layout, header.t, header.r,
                                                      header.rd)
        else:
            self._check_same_run(header)
            cfg, drop = header.config, {}
            for name, p in (self._progress or {}).items():
                k = len(p.metrics)
                going_on = p.verdict is None or p.verdict.status == "iteration_limit"
                drop[name] = bool(k) and going_on and k < cfg.iterations and (
                    not cfg.output.keeps(k, last=False))
            self._writer = h5store.StoreWriter.reopen(store, drop)
        self._write_info("running")

    def _check_same_run(self, header: RunHeader) -> None:
        old = self._old
        sha = old.get("plant", {}).get("sha256")
        if sha and header.plant_info.get("sha256") != sha:
            raise ConfigError(
                f"{self.path}: the plant's FMU changed since the run started (sha256 "
                f"{header.plant_info.get('sha256')} now, {sha} then); refusing to resume")
        with h5store.open_store(self.path / h5store.STORE_FILE) as f:
            same = np.array_equal(f["t"][:], header.t) and np.array_equal(f["r"][:], header.r)
        if not same or list(header.output_names) != old["signals"]["output_names"]:
            raise ConfigError(f"{self.path}: the time grid, reference or outputs differ "
                              "from the stored run; refusing to resume")

    def trial(self, law: str, trial: TrialResult, metrics: TrialMetrics,
              next_input: np.ndarray | None, last: bool) -> None:
        """Append trial ``trial.iteration`` of ``law`` to ``run.h5`` and commit it."""
        t0 = time.perf_counter()
        keep = self._header.config.output.keeps(trial.iteration, last)
        signals = {f: getattr(trial, f) for f in h5store.FIELDS} if keep else None
        row = np.fromiter((v for d in (metrics.max_abs_error, metrics.rms_error,
                                       metrics.peak_input, metrics.start_input,
                                       metrics.rms_input,
                                       {"c": metrics.input_change, "s": metrics.saturated})
                           for v in d.values()), float)
        notes = (metrics.nonfinite or "", metrics.failure or "")
        try:
            self._writer.append(law, trial.iteration, signals, row, notes, next_input)
        except OSError as exc:  # a full disk, a quota: name the file (h5py does not)
            raise OutputError(
                f"{self.path / h5store.STORE_FILE}: cannot be written "
                f"({exc.strerror or exc}); the trials completed before trial "
                f"{trial.iteration} of law {law!r} are kept") from None
        self.write_seconds += time.perf_counter() - t0

    def warnings(self, messages) -> None:
        """Record new warnings in ``run.json``."""
        fresh = [m for m in messages if m not in self._warnings]
        if fresh:
            self._warnings += fresh
            self._write_info("running")

    def end_law(self, law: str, verdict: Verdict) -> None:
        """Record ``law``'s verdict in ``run.h5`` and ``run.json``."""
        self._verdicts[law] = verdict
        self._writer.set_verdict(law, {"status": verdict.status, "reason": verdict.reason,
                                       "iterations": verdict.iterations})
        self._write_info("running")

    def _write_info(self, status: str) -> None:
        info = run_json(self._header, self._verdicts, self._warnings, status=status,
                        created=self._created, resumed=self._resumed)
        self._created = info["created"]
        atomic_write_text(self.path / "run.json", json.dumps(info, indent=2) + "\n")

    def close(self) -> None:
        """Close ``run.h5``; write the tables and the final ``run.json`` if every law
        ended, else mark the run interrupted. Releases the directory's lock."""
        try:
            if self._writer is not None:
                writer, self._writer = self._writer, None
                writer.close()
                laws = [law.name for law in self._header.config.laws]
                if all(name in self._verdicts for name in laws):
                    self._write_tables(laws)
                    self._write_info("complete")
                else:
                    self._write_info("interrupted")
        finally:
            if self._fd is not None:
                os.close(self._fd)
                self._fd = None
                if self._header is None and self._old is None:  # nothing was written
                    (self.path / _LOCK).unlink(missing_ok=True)

    def _write_tables(self, laws: list[str]) -> None:
        arrays = {}
        with h5store.open_store(self.path / h5store.STORE_FILE) as f:
            for name in laws:
                arrays[name] = h5store.read_progress(f, name)[0]
        names = self._header
        atomic_write_text(self.path / "metrics.csv",
                          metrics_csv(arrays, list(names.reference_names)))
        atomic_write_text(self.path / "inputs.csv",
                          inputs_csv(arrays, list(names.config.plant.inputs)))

    def __enter__(self) -> RunStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _metrics(iteration: int, a: dict, *, j_row: int, refs: list[str], inputs: list[str],
             n: int, note: tuple[str, str]) -> TrialMetrics:
    """A :class:`TrialMetrics` rebuilt from one row of the store (same floats)."""
    max_abs = a["max_abs_error"][j_row]
    return TrialMetrics(
        iteration=iteration,
        max_abs_error=dict(zip(refs, map(float, max_abs), strict=True)),
        rms_error=dict(zip(refs, map(float, a["rms_error"][j_row]), strict=True)),
        peak_input=dict(zip(inputs, map(float, a["peak_abs"][j_row]), strict=True)),
        start_input=dict(zip(inputs, map(float, a["start_abs"][j_row]), strict=True)),
        rms_input=dict(zip(inputs, map(float, a["rms_input"][j_row]), strict=True)),
        max_tracked_error=float(np.max(max_abs[:n])) if n else float("nan"),
        nonfinite=note[0] or None,
        failure=note[1] or None,
        saturated=int(a["saturated"][j_row, 0]) if a["saturated"].size else 0,
        input_change=float(a["input_change"][j_row, 0]) if a["input_change"].size
        else float("nan"),
    )


def record_run(config: ExperimentConfig, directory: str | os.PathLike, *,
               overwrite: bool = False, quiet: bool = False, compiled: bool = True,
               plant=None) -> ExperimentResult:
    """Run ``config``, streaming every trial into the run directory ``directory``.

    Returns the :class:`ExperimentResult` (metrics and last trials; the signals are in
    the directory: ``load_run(directory).trial(law, k)``).
    """
    with RunStore(directory, overwrite=overwrite) as store:
        return run_experiment(config, quiet=quiet, compiled=compiled, plant=plant,
                              sink=store)


def resume_run(directory: str | os.PathLike, *, iterations: int | None = None,
               quiet: bool = False, compiled: bool = True, plant=None) -> ExperimentResult:
    """Continue the run in ``directory`` from its last complete trial, up to
    ``iterations`` trials per law in total (default: the run's own). The result and the
    directory are the same as those of an uninterrupted run of that length. ``plant``:
    the plant object the run was made with, if it was not opened from its configuration.

    Raises
    ------
    ConfigError
        If ``directory`` is not a resumable run, another process writes it, or its FMU
        changed.
    """
    with RunStore(directory, resume=True) as store:
        cfg = store.experiment()
        if iterations is not None:
            cfg = dataclasses.replace(cfg, iterations=iterations)
        progress = store.progress(cfg)
        return run_experiment(cfg, quiet=quiet, compiled=compiled, plant=plant, sink=store,
                              resume=progress)


def save_run(result: ExperimentResult, directory: str | Path, *, overwrite: bool = False
             ) -> Path:
    """Write a result kept in memory (``run_experiment(cfg, keep_trials=True)``) into the
    run directory ``directory``, as a whole: it is written next to its destination and
    renamed into place (an existing run, replaced only with ``overwrite=True``, is swapped
    atomically with ``renameat2(RENAME_EXCHANGE)`` where Linux offers it). Such a run
    cannot be resumed (the next inputs were not kept).

    Raises
    ------
    ConfigError
        If ``result`` kept no trials, or ``directory`` already holds a run and
        ``overwrite`` is False, or holds something that is not a run.
    """
    if any(lr.kept_trials is None for lr in result.laws):
        raise ConfigError("save_run: the result holds no trial signals; run with "
                          "keep_trials=True, or stream the run with record_run(cfg, dir)")
    target = Path(directory).resolve()
    check_run_target(target, overwrite=overwrite)
    target.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale_staging(target)
    staging = Path(tempfile.mkdtemp(dir=target.parent,
                                    prefix=f".{target.name}.partial-{os.getpid()}-"))
    try:
        os.chmod(staging, dir_mode())
        with RunStore(staging, overwrite=True) as store:
            store.begin(RunHeader(result.config, result.t, result.r, result.rd,
                                  result.reference_names, result.output_names,
                                  result.plant_info))
            store.warnings(list(result.warnings))
            for lr in result.laws:
                n = len(lr.kept_trials)
                for i, (tr, m) in enumerate(zip(lr.kept_trials, lr.metrics, strict=True)):
                    store.trial(lr.law.name, tr, m, None, i == n - 1)
                store.end_law(lr.law.name, lr.verdict)
        if target.exists() and _exchange(staging, target):
            shutil.rmtree(staging, ignore_errors=True)  # now holds the previous run
        elif target.exists():  # no atomic exchange: a short window without the run
            old = target.with_name(f".{target.name}.old-{os.getpid()}")
            os.replace(target, old)
            os.replace(staging, target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(staging, target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return target


def check_run_target(target: Path, *, overwrite: bool) -> None:
    """Refuse to write a run into ``target`` unless it is absent, empty, or (with
    ``overwrite``) a previous run directory.

    Raises
    ------
    ConfigError
        Naming the directory and what it holds.
    """
    if not target.exists():
        return
    if not target.is_dir():
        raise ConfigError(f"{target}: exists and is not a directory; choose another --out")
    names = {p.name for p in target.iterdir()}
    if not names or names <= _STARTING:  # empty, or a run that died before its run.json
        return
    if not overwrite:
        raise ConfigError(
            f"{target}: already holds a run; choose another --out, pass --overwrite, or "
            f"continue it with --resume"
        )
    try:
        fmt = json.loads((target / "run.json").read_text()).get("format")
    except (OSError, ValueError, AttributeError):
        fmt = None
    if fmt not in (RUN_FORMAT, "ilc-cosim-run/1"):
        raise ConfigError(
            f"{target}: is not empty and is not an ilc-cosim run directory (no valid "
            f"run.json); refusing to replace it even with --overwrite"
        )


def _clear_run(target: Path) -> None:
    """Delete the previous run in ``target`` (refused while another process writes it)."""
    fd = _lock(target)
    try:
        old = target.with_name(f".{target.name}.old-{os.getpid()}")
        os.replace(target, old)
        shutil.rmtree(old, ignore_errors=True)
    finally:
        os.close(fd)


def _exchange(a: Path, b: Path) -> bool:
    """Swap the directories ``a`` and ``b`` atomically (Linux ``renameat2``); False if
    the system cannot."""
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    return fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0


def _remove_stale_staging(target: Path) -> None:
    """Delete staging directories of ``target`` left by writer processes that died."""
    for path in target.parent.glob(f".{target.name}.partial-*-*"):
        pid = path.name[len(f".{target.name}.partial-"):].split("-", 1)[0]
        if not pid.isdigit():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            shutil.rmtree(path, ignore_errors=True)
        except OSError:
            pass
