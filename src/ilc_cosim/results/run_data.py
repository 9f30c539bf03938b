"""A run directory read back: :func:`load_run` and :class:`RunData`.

Reading is lazy: ``load_run`` reads ``run.json`` and the metric tables; one trial
(``run.trial(law, k)``) or one signal of every stored trial (``run.signal(law, "q1")``)
is read from ``run.h5`` on demand, without the rest. A run that is still being written,
or whose writer was killed, reads the same way: its complete trials only.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import json
from collections.abc import Iterator
from functools import cached_property
from pathlib import Path

import numpy as np

from ilc_cosim.exceptions import ConfigError
from ilc_cosim.master.trial import TrialResult
from ilc_cosim.results import h5store
from ilc_cosim.results.run_files import RUN_FORMAT

__all__ = ["RunData", "load_run"]


@dataclasses.dataclass(frozen=True)
class RunData:
    """A run directory: ``run.json`` (``info``), the metric tables, lazy signals.

    Attributes
    ----------
    path : Path
    info : dict
        The content of ``run.json``.
    metrics : list of dict
        Rows of ``metrics.csv`` (``law, iteration, signal, max_abs_error, rms_error``).
    inputs : list of dict
        Rows of ``inputs.csv`` (``law, iteration, input, peak_abs, start_abs, rms``).
    """

    path: Path
    info: dict
    metrics: list[dict]
    inputs: list[dict]

    @property
    def _swmr(self) -> bool:
        """Read ``run.h5`` in SWMR mode unless the run is complete (see ``open_store``)."""
        return self.info.get("status") != "complete"

    @property
    def store_path(self) -> Path:
        """The signal store, ``run.h5``."""
        return self.path / h5store.STORE_FILE

    @property
    def law_names(self) -> list[str]:
        """Names of the laws, in run order."""
        return [law["name"] for law in self.info["laws"]]

    @property
    def status(self) -> str:
        """``"complete"``, ``"running"`` (being written, or its writer was killed) or
        ``"interrupted"`` (stopped by an error)."""
        return self.info.get("status", "complete")

    @cached_property
    def _grid(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        with h5store.open_store(self.store_path, swmr=self._swmr) as f:
            return f["t"][:], f["r"][:], f["rd"][:]

    @property
    def t(self) -> np.ndarray:
        """Time grid, s."""
        return self._grid[0]

    @property
    def r(self) -> np.ndarray:
        """Reference values ``(n_samples, n_ref)`` of ``info["signals"]["reference_names"]``."""
        return self._grid[1]

    @property
    def rd(self) -> np.ndarray:
        """Reference rates, like :attr:`r`."""
        return self._grid[2]

    def _check_law(self, law: str) -> None:
        if law not in self.law_names:
            raise KeyError(f"no law named {law!r} in {self.path}; have {self.law_names}")

    def complete_trials(self, law: str) -> int:
        """Number of complete trials of ``law``."""
        self._check_law(law)
        with h5store.open_store(self.store_path, swmr=self._swmr) as f:
            return h5store.committed(f, law)

    def kept_iterations(self, law: str) -> list[int]:
        """Trials of ``law`` whose full signals are stored (see ``[output] store``)."""
        self._check_law(law)
        with h5store.open_store(self.store_path, swmr=self._swmr) as f:
            return [int(k) for k in h5store.kept_iterations(f, law)]

    def trial(self, law: str, iteration: int) -> TrialResult:
        """The signals of trial ``iteration`` (1-based) of ``law``, read alone.

        Raises
        ------
        KeyError
            If the law is unknown or the trial's signals are not stored.
        """
        self._check_law(law)
        with _reading(self.store_path), h5store.open_store(self.store_path, swmr=self._swmr) as f:
            arrays = h5store.read_trial(f, law, iteration)
            note = f[f"laws/{law}/notes"][iteration - 1][1].decode(errors="replace")
        return TrialResult(iteration=iteration, failure=note or None, **arrays)

    def signal(self, law: str, name: str, field: str | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
        """One signal of every stored trial of ``law``, read alone.

        Parameters
        ----------
        name : str
            An output (``"q1"``, ``"x"``) or an input (``"tau1"``) name.
        field : {"y", "u", "u_ff", "e", "de", "kp", "kd"} or None
            Which recorded array; default ``"y"`` for an output and ``"u"`` for an input.
            ``e, de, kp, kd`` take a tracked output's name, ``u_ff`` an input's.

        Returns
        -------
        iterations : ndarray of int, shape (n_kept,)
        values : ndarray, shape (n_kept, n_samples)
        """
        self._check_law(law)
        names = self.info["signals"]
        columns = {"y": names["output_names"], "u": names["inputs"],
                   "u_ff": names["inputs"], "e": names["tracked"], "de": names["tracked"],
                   "kp": names["tracked"], "kd": names["tracked"]}
        if field is None:
            field = "y" if name in names["output_names"] else "u"
        if field not in columns:
            raise KeyError(f"field: expected one of {', '.join(columns)}, got {field!r}")
        if name not in columns[field]:
            raise KeyError(f"{field}: no signal {name!r}; have {', '.join(columns[field])}")
        with _reading(self.store_path), h5store.open_store(self.store_path, swmr=self._swmr) as f:
            return h5store.read_column(f, law, field, columns[field].index(name))

    def learning(self, law: str) -> dict[str, np.ndarray]:
        """Per-trial ``input_change`` (``||u_ff,k+1 - u_ff,k||_2``, NaN for the last trial)
        and ``saturated`` (samples at an actuator limit) of ``law``, from ``run.h5``."""
        self._check_law(law)
        with _reading(self.store_path), h5store.open_store(self.store_path, swmr=self._swmr) as f:
            a, _, _, _ = h5store.read_progress(f, law)
        return {key: a[key][:, 0] if a[key].size else np.zeros(0)
                for key in ("input_change", "saturated")}

    def analysis(self) -> dict | None:
        """The content of ``analysis.json`` (written by ``ilc-cosim analyze``), or None."""
        path = self.path / "analysis.json"
        if not path.is_file():
            return None
        try:
            return json.loads(path.read_text())
        except ValueError as exc:
            raise ConfigError(f"{path}: malformed analysis file: {exc}") from None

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


def _metrics_from_store(path: Path, info: dict) -> tuple[list[dict], list[dict]]:
    """The metric tables of a run still being written (or killed), from ``run.h5``."""
    names = info["signals"]
    refs, inputs = names["reference_names"], names["inputs"]
    metrics, inp = [], []
    with h5store.open_store(path / h5store.STORE_FILE) as f:
        for law in (x["name"] for x in info["laws"]):
            a, _, _, _ = h5store.read_progress(f, law)
            for i in range(a["max_abs_error"].shape[0]):
                metrics += [{"law": law, "iteration": i + 1, "signal": s,
                             "max_abs_error": float(a["max_abs_error"][i, j]),
                             "rms_error": float(a["rms_error"][i, j])}
                            for j, s in enumerate(refs)]
                inp += [{"law": law, "iteration": i + 1, "input": s,
                         "peak_abs": float(a["peak_abs"][i, j]),
                         "start_abs": float(a["start_abs"][i, j]),
                         "rms": float(a["rms_input"][i, j])} for j, s in enumerate(inputs)]
    return metrics, inp


def load_run(directory: str | Path) -> RunData:
    """Read a run directory (complete, being written, or left by a killed writer).

    Raises
    ------
    ConfigError
        If a file is missing or malformed (naming it).
    """
    path = Path(directory)
    if not (path / "run.json").is_file():
        raise ConfigError(f"{path}: not a run directory (missing run.json)")
    with _reading(path / "run.json"):
        info = json.loads((path / "run.json").read_text())
        if not isinstance(info, dict) or not isinstance(info.get("laws"), list) or not all(
                isinstance(law, dict) and "name" in law for law in info["laws"]):
            raise ValueError("expected a JSON object with a list of named laws")
    fmt = info.get("format")
    if fmt != RUN_FORMAT:
        hint = " (an older ilc-cosim's run with signals.npz: run it again)" if (
            fmt == "ilc-cosim-run/1") else ""
        raise ConfigError(f"{path / 'run.json'}: format {fmt!r}, expected "
                          f"{RUN_FORMAT!r}{hint}")
    if not (path / h5store.STORE_FILE).is_file():
        raise ConfigError(f"{path}: not a run directory (missing {h5store.STORE_FILE})")
    complete = info.get("status") == "complete"
    for name in ("metrics.csv", "inputs.csv") if complete else ():
        if not (path / name).is_file():
            raise ConfigError(f"{path}: not a run directory (missing {name})")
    if complete:
        with _reading(path / "metrics.csv"):
            metrics = _read_csv(path / "metrics.csv", ("max_abs_error", "rms_error"))
        with _reading(path / "inputs.csv"):
            inputs = _read_csv(path / "inputs.csv", ("peak_abs", "start_abs", "rms"))
    else:
        with _reading(path / h5store.STORE_FILE):
            metrics, inputs = _metrics_from_store(path, info)
    return RunData(path, info, metrics, inputs)


@contextlib.contextmanager
def _reading(path: Path) -> Iterator[None]:
    """Turn any failure to read or parse the run file ``path`` (truncated, bit-flipped,
    not what it should be) into one :class:`ConfigError` naming it."""
    try:
        yield
    except (ConfigError, KeyError):  # KeyError: an unknown law or trial, said as such
        raise
    except (OSError, ValueError, TypeError, IndexError, EOFError, RuntimeError,
            csv.Error) as exc:
        what = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        raise ConfigError(f"{path}: unreadable or corrupt run file ({what}); rerun the "
                          "experiment to rewrite it") from None
