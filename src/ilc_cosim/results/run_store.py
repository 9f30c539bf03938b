"""Results on disk: the run directory, written atomically.

A run directory holds:

* ``metrics.csv`` — tidy: ``law, iteration, signal, max_abs_error, rms_error``;
* ``inputs.csv`` — ``law, iteration, input, peak_abs, start_abs, rms``;
* ``signals.npz`` — compressed arrays of every trial: ``<law>__<field>`` with shape
  ``(n_trials, n_samples, n_signals)`` for ``y, u, u_ff, e, de, kp, kd``, plus ``t``,
  ``r`` and ``rd``;
* ``run.json`` — the full configuration, names of every signal, verdicts, package
  versions, plant identity (FMU checksum), warnings and the date.

The whole directory is first written next to its destination and then renamed into
place (an existing run, replaced only with ``overwrite=True``, is swapped atomically with
``renameat2(RENAME_EXCHANGE)`` where Linux offers it), so a crash never leaves a torn
run. Staging directories of writers that were killed are removed by the next save.
"""

from __future__ import annotations

import contextlib
import csv
import ctypes
import dataclasses
import io
import json
import os
import platform
import shutil
import tempfile
import zipfile
import zlib
from collections.abc import Iterator
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from ilc_cosim.atomic import dir_mode
from ilc_cosim.exceptions import ConfigError, OutputError
from ilc_cosim.master.experiment import ExperimentResult

__all__ = ["save_run", "load_run", "RunData", "check_run_target", "package_versions", "run_json"]

SIGNAL_FIELDS = ("y", "u", "u_ff", "e", "de", "kp", "kd")


def package_versions() -> dict[str, str]:
    """Versions of Python and of the packages that determine the results."""
    out = {"python": platform.python_version()}
    for name in ("ilc-cosim", "numpy", "casadi", "fmpy", "control", "scipy", "matplotlib"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _jsonable(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: _jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict) or hasattr(obj, "items"):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    return obj


def _law_json(lr) -> dict:
    law = lr.law
    return {
        "name": law.name,
        "type": law.type_name,
        "mode": law.mode,
        "gains": (_jsonable(law.gains) if law.model_based is None
                  else law.model_based.as_dict()),
        "lead": law.lead,
        "forgetting": law.forgetting,
        "q_filter": _jsonable(law.q_filter),
        "input_limit": _jsonable(law.input_limit),
        "feedback": _jsonable(law.feedback),
        "verdict": _jsonable(lr.verdict),
        "learning": {
            "input_change": [m.input_change if np.isfinite(m.input_change) else None
                             for m in lr.metrics],
            "saturated_samples": [m.saturated for m in lr.metrics],
        },
    }


def _csv(rows: list[list[Any]], header: list[str]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return buf.getvalue()


def run_json(result: ExperimentResult) -> dict:
    """The content of ``run.json`` for ``result``."""
    cfg = result.config
    return {
        "format": "ilc-cosim-run/1",
        "name": cfg.name,
        "description": cfg.description,
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "source": cfg.source,
        "config": {
            "plant": _jsonable(cfg.plant),
            "trial": _jsonable(cfg.trial),
            "reference": {
                "signals": dict(cfg.reference.expressions),
                "constants": dict(cfg.reference.constants),
                "csv": cfg.reference.csv_path,
            },
            "iterations": cfg.iterations,
            "stop": _jsonable(cfg.stop),
        },
        "laws": [_law_json(lr) for lr in result.laws],
        "signals": {
            "output_names": list(result.output_names),
            "reference_names": list(result.reference_names),
            "tracked": list(cfg.plant.outputs),
            "inputs": list(cfg.plant.inputs),
            "monitor": list(cfg.plant.monitor),
        },
        "plant": result.plant_info,
        "versions": package_versions(),
        "warnings": list(result.warnings),
        "ok": result.ok,
    }


def save_run(result: ExperimentResult, directory: str | Path, *, overwrite: bool = False) -> Path:
    """Write ``result`` into the run directory ``directory`` (atomically, as a whole).

    With ``overwrite`` only an empty directory or a previous run directory (its
    ``run.json`` says ``"format": "ilc-cosim-run/1"``) is replaced: any other directory is
    left alone, so a mistyped ``--out`` never deletes unrelated files.

    Raises
    ------
    ConfigError
        If ``directory`` already holds a run and ``overwrite`` is False, or holds
        something that is not a run, or is not a directory.
    OutputError
        If a file cannot be written (read-only folder, full disk), naming it.
    """
    target = Path(directory).resolve()
    check_run_target(target, overwrite=overwrite)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        _remove_stale_staging(target)
        staging = Path(tempfile.mkdtemp(dir=target.parent,
                                        prefix=f".{target.name}.partial-{os.getpid()}-"))
    except OSError as exc:
        raise OutputError(f"{target.parent}: cannot write the run {target.name} there "
                          f"({exc.strerror or exc})") from None
    try:
        os.chmod(staging, dir_mode())
        _write_contents(result, staging, target)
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
    if not any(target.iterdir()):
        return
    if not overwrite:
        raise ConfigError(
            f"{target}: already holds a run; choose another --out or pass --overwrite"
        )
    try:
        fmt = json.loads((target / "run.json").read_text()).get("format")
    except (OSError, ValueError, AttributeError):
        fmt = None
    if fmt != "ilc-cosim-run/1":
        raise ConfigError(
            f"{target}: is not empty and is not an ilc-cosim run directory (no valid "
            f"run.json); refusing to replace it even with --overwrite"
        )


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


def _write_contents(result: ExperimentResult, out: Path, final: Path) -> None:
    metric_rows, input_rows = [], []
    arrays: dict[str, np.ndarray] = {"t": result.t, "r": result.r, "rd": result.rd}
    for lr in result.laws:
        name = lr.law.name
        for m in lr.metrics:
            for sig in m.max_abs_error:
                metric_rows.append([name, m.iteration, sig, repr(m.max_abs_error[sig]),
                                    repr(m.rms_error[sig])])
            for inp in m.peak_input:
                input_rows.append([name, m.iteration, inp, repr(m.peak_input[inp]),
                                   repr(m.start_input[inp]), repr(m.rms_input[inp])])
        for f in SIGNAL_FIELDS:
            arrays[f"{name}__{f}"] = np.stack([getattr(tr, f) for tr in lr.trials])
    writers = {
        "metrics.csv": lambda p: p.write_text(
            _csv(metric_rows, ["law", "iteration", "signal", "max_abs_error", "rms_error"])),
        "inputs.csv": lambda p: p.write_text(
            _csv(input_rows, ["law", "iteration", "input", "peak_abs", "start_abs", "rms"])),
        "signals.npz": lambda p: np.savez_compressed(p, **arrays),
        "run.json": lambda p: p.write_text(json.dumps(run_json(result), indent=2) + "\n"),
    }
    for name, write in writers.items():
        try:
            write(out / name)
        except OSError as exc:  # a full disk, a quota: name the file (zipfile does not)
            raise OutputError(f"{final / name}: cannot be written ({exc.strerror or exc}); "
                              f"the run is not saved (staged in {out}, now removed)") from None


@dataclasses.dataclass(frozen=True)
class RunData:
    """A run directory read back: ``run.json``, the metric tables and lazy signals."""

    path: Path
    info: dict
    metrics: list[dict]
    inputs: list[dict]

    def signals(self) -> dict[str, np.ndarray]:
        """All arrays of ``signals.npz`` (loaded on demand).

        Raises
        ------
        ConfigError
            Naming the file, if it is truncated, corrupt or unreadable.
        """
        path = self.path / "signals.npz"
        with _reading(path):
            with np.load(path, allow_pickle=False) as data:
                return {k: data[k] for k in data.files}

    def analysis(self) -> dict | None:
        """The content of ``analysis.json`` (written by ``ilc-cosim analyze``), or None."""
        path = self.path / "analysis.json"
        if not path.is_file():
            return None
        try:
            return json.loads(path.read_text())
        except ValueError as exc:
            raise ConfigError(f"{path}: malformed analysis file: {exc}") from None

    @property
    def law_names(self) -> list[str]:
        """Names of the laws, in run order."""
        return [law["name"] for law in self.info["laws"]]

    def curve(self, law: str, signal: str, column: str = "max_abs_error") -> np.ndarray:
        """Per-iteration values of ``column`` for ``law`` and ``signal``."""
        rows = [m for m in self.metrics if m["law"] == law and m["signal"] == signal]
        rows.sort(key=lambda m: m["iteration"])
        return np.array([m[column] for m in rows])


def _read_csv(path: Path, numeric: tuple[str, ...]) -> list[dict]:
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    for row in rows:
        row["iteration"] = int(row["iteration"])
        for key in numeric:
            row[key] = float(row[key])
    return rows


def load_run(directory: str | Path) -> RunData:
    """Read a run directory written by :func:`save_run`.

    Raises
    ------
    ConfigError
        If a file is missing or malformed (naming it).
    """
    path = Path(directory)
    for name in ("run.json", "metrics.csv", "inputs.csv", "signals.npz"):
        if not (path / name).is_file():
            raise ConfigError(f"{path}: not a run directory (missing {name})")
    with _reading(path / "run.json"):
        info = json.loads((path / "run.json").read_text())
        if not isinstance(info, dict) or not isinstance(info.get("laws"), list):
            raise ValueError("expected a JSON object with a list of laws")
        if not all(isinstance(law, dict) and "name" in law for law in info["laws"]):
            raise ValueError("every entry of 'laws' needs a name")
    with _reading(path / "metrics.csv"):
        metrics = _read_csv(path / "metrics.csv", ("max_abs_error", "rms_error"))
    with _reading(path / "inputs.csv"):
        inputs = _read_csv(path / "inputs.csv", ("peak_abs", "start_abs", "rms"))
    return RunData(path, info, metrics, inputs)


@contextlib.contextmanager
def _reading(path: Path) -> Iterator[None]:
    """Turn any failure to read or parse the run file ``path`` into one ConfigError."""
    try:
        yield
    except ConfigError:
        raise
    except (OSError, ValueError, KeyError, TypeError, IndexError, EOFError, csv.Error,
            zipfile.BadZipFile, zlib.error) as exc:
        what = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        raise ConfigError(f"{path}: unreadable or corrupt run file ({what}); rerun the "
                          "experiment to rewrite it") from None
