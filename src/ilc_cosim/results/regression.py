"""Regression baselines: compare a run's error curves against reviewed reference files.

A baseline directory holds two small text files meant to be reviewed in a diff:

* ``curves.csv`` — ``law, iteration, signal, max_abs_error, rms_error``, floats written
  with ``repr`` so they read back bit for bit;
* ``policy.json`` — the format version, the tolerances ``rtol`` and ``atol``, the columns
  that are checked and the name and source of the run the baseline was taken from.

Tolerance policy
----------------
Every ``(law, signal, iteration, column)`` value is checked on its own, with a relative
plus an absolute tolerance (signal units)::

    band = atol + rtol * |baseline|
    pass  if |current - baseline| <= band

The check is **two-sided** by default: a value that moved *down* by more than the band
is a change too, and fails. The curves are errors, so a lower value looks like an
improvement, but a metric that is biased low (a wrong normalisation, a sample left out)
looks exactly the same; a baseline that only fails when errors grow would let it pass.
A reviewer who has checked that a lower error is real accepts it explicitly: with
``accept_improvements`` (``"accept_improvements": true`` in ``policy.json``, or the
argument of :func:`check_baseline` / :func:`save_baseline`) only ``current <= baseline +
band`` is required. Either way, values below the band are listed in
:attr:`CheckResult.improvements` (and, unless accepted, among the failures); smaller
differences are numerical noise and are not listed. A non-finite current value fails.
A law, signal or iteration of the baseline that is missing from the current run
fails; ones present only in the current run are reported in :attr:`CheckResult.extra`
but do not fail. ``rtol``/``atol`` given to :func:`check_baseline` (e.g. on the command
line) override those of ``policy.json``.

Regenerating baselines on purpose
---------------------------------
When a change is *meant* to alter the curves, rewrite the baseline and commit the diff of
``curves.csv`` with the change:

* from a run directory: ``ilc-cosim baseline save RUN_DIR BASELINE_DIR [--rtol R --atol A]``;
* from tests using the ``ilc_regression`` pytest fixture: run pytest with
  ``ILC_REGEN_BASELINES=1`` in the environment or with ``--ilc-regen-baselines``.

Regenerating keeps nothing of the old baseline except, through the fixture, its tolerances.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ilc_cosim.atomic import atomic_path, atomic_write_text
from ilc_cosim.exceptions import RegressionError
from ilc_cosim.master.experiment import ExperimentResult
from ilc_cosim.results.run_store import RunData, load_run

__all__ = [
    "FORMAT",
    "COLUMNS",
    "DEFAULT_RTOL",
    "DEFAULT_ATOL",
    "Policy",
    "Deviation",
    "CheckResult",
    "save_baseline",
    "load_baseline",
    "check_baseline",
    "plot_check",
    "baseline_main_save",
    "baseline_main_check",
]

FORMAT = "ilc-cosim-baseline/1"
COLUMNS = ("max_abs_error", "rms_error")
HEADER = ["law", "iteration", "signal", *COLUMNS]
DEFAULT_RTOL = 1e-6
DEFAULT_ATOL = 1e-12
CURVES_FILE = "curves.csv"
POLICY_FILE = "policy.json"
_MAX_LISTED = 40

Key = tuple[str, str, int]  # (law, signal, iteration)
Curves = dict[Key, dict[str, float]]
RunLike = RunData | ExperimentResult | str | os.PathLike


@dataclass(frozen=True)
class Policy:
    """Tolerances and provenance of a baseline (the content of ``policy.json``).

    Attributes
    ----------
    rtol, atol : float
        Relative (dimensionless) and absolute (signal units) tolerance, >= 0.
    columns : tuple of str
        The metric columns that are checked (a subset of :data:`COLUMNS`).
    run_name, run_source : str
        The run the baseline was taken from.
    accept_improvements : bool
        Let values below the tolerance band pass (one-sided check); default False: a
        change in either direction beyond the band fails.
    """

    rtol: float = DEFAULT_RTOL
    atol: float = DEFAULT_ATOL
    columns: tuple[str, ...] = COLUMNS
    run_name: str = ""
    run_source: str = ""
    accept_improvements: bool = False

    def __post_init__(self) -> None:
        for name in ("rtol", "atol"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                math.isfinite(value) and value >= 0
            ):
                raise RegressionError(f"{name}: expected a finite number >= 0, got {value!r}")
        if not isinstance(self.accept_improvements, bool):
            raise RegressionError(f"accept_improvements: expected true or false, got "
                                  f"{self.accept_improvements!r}")
        unknown = [c for c in self.columns if c not in COLUMNS]
        if unknown or not self.columns:
            raise RegressionError(
                f"columns: expected a non-empty subset of {list(COLUMNS)}, got {list(self.columns)}"
            )

    def limit(self, baseline: float) -> float:
        """The largest current value that passes for ``baseline``."""
        return baseline + self.atol + self.rtol * abs(baseline)

    def lower(self, baseline: float) -> float:
        """The smallest current value that is not a change for ``baseline`` (below it: an
        improvement, which fails unless :attr:`accept_improvements`)."""
        return baseline - self.atol - self.rtol * abs(baseline)


@dataclass(frozen=True)
class Deviation:
    """One checked value that failed, went missing, or improved beyond the tolerance.

    ``current`` is NaN when the value is missing from the current run.
    """

    law: str
    signal: str
    iteration: int
    column: str
    baseline: float
    current: float
    limit: float
    missing: bool = False
    #: True for a value below the tolerance band (an improvement, or a bias)
    below: bool = False

    @property
    def relative(self) -> float:
        """``(current - baseline) / |baseline|`` (inf when the baseline is 0)."""
        diff = self.current - self.baseline
        if self.baseline == 0:
            return 0.0 if diff == 0 else math.copysign(math.inf, diff)
        return diff / abs(self.baseline)

    def describe(self) -> str:
        """One line naming the item and by how much it deviates."""
        where = f"law {self.law!r}, signal {self.signal!r}, iteration {self.iteration}, "
        if self.missing:
            return (f"{where}{self.column}: missing from the current run "
                    f"(baseline {self.baseline:.6g})")
        if self.below:
            band = self.limit - self.baseline
            return (
                f"{where}{self.column}: baseline {self.baseline:.6g}, current "
                f"{self.current:.6g} ({self.relative:+.2%}; below the band "
                f"{self.baseline - band:.6g}: lower, but a change; accept it with "
                f"accept_improvements)"
            )
        return (
            f"{where}{self.column}: baseline {self.baseline:.6g}, current {self.current:.6g} "
            f"({self.relative:+.2%}; limit {self.limit:.6g})"
        )


@dataclass(frozen=True)
class CheckResult:
    """Outcome of :func:`check_baseline`.

    Attributes
    ----------
    baseline_dir : Path
    policy : Policy
        The policy applied (with any ``rtol``/``atol`` overrides).
    failures : tuple of Deviation
        Values of both runs where the current one is above its limit or non-finite (the
        regressions) or, unless the policy accepts improvements, below the tolerance band.
    improvements : tuple of Deviation
        Values below the baseline by more than the tolerance band.
    extra : tuple of (law, signal, iteration)
        Items of the current run that the baseline does not hold (reported, not failed).
    n_checked : int
        Number of values compared (present in both the baseline and the current run).
    missing : tuple of Deviation
        Baseline values the current run does not hold (e.g. a shorter run): they fail the
        check but are not compared, and the summary lists them in one line per law.
    baseline, current : dict
        ``(law, signal, iteration) -> {column: value}`` of both sides (for plotting).
    """

    baseline_dir: Path
    policy: Policy
    failures: tuple[Deviation, ...]
    improvements: tuple[Deviation, ...]
    extra: tuple[Key, ...]
    n_checked: int
    baseline: Mapping[Key, Mapping[str, float]] = field(repr=False, default_factory=dict)
    current: Mapping[Key, Mapping[str, float]] = field(repr=False, default_factory=dict)
    missing: tuple[Deviation, ...] = ()

    @property
    def ok(self) -> bool:
        """True when nothing regressed or went missing."""
        return not self.failures and not self.missing

    def missing_text(self) -> str:
        """The missing values in one line: ``law 'pd': trials 11-30 (40 values); ...``."""
        by_law: dict[str, set[int]] = {}
        for d in self.missing:
            by_law.setdefault(d.law, set()).add(d.iteration)
        parts = []
        for law, its in by_law.items():
            n = sum(d.law == law for d in self.missing)
            parts.append(f"law {law!r}: {'trial' if len(its) == 1 else 'trials'} "
                         f"{_ranges(sorted(its))} ({n} values)")
        return "; ".join(parts)

    def summary(self) -> str:
        """Human-readable report: verdict, counts, the regressions first, the missing
        values in one line, then the improvements and the extra items."""
        p = self.policy
        verdict = "PASSED" if self.ok else "FAILED"
        regressed = [d for d in self.failures if not d.below]
        lines = [
            f"baseline check {verdict} against {self.baseline_dir} "
            f"(rtol={p.rtol:g}, atol={p.atol:g}, "
            f"{'one-sided' if p.accept_improvements else 'two-sided'}; "
            f"columns {', '.join(p.columns)}): "
            f"{self.n_checked} values compared, {len(regressed)} regressed, "
            f"{len(self.improvements)} improved"
            + (f"; {len(self.missing)} baseline values missing from the current run"
               if self.missing else "") + (f"; {len(self.extra)} extra" if self.extra else "")
        ]
        lower = ("improved" if p.accept_improvements else
                 "lower than the baseline beyond the tolerance (a change: fails unless "
                 "accept_improvements)")
        if regressed:
            lines.append("regressed:")
            lines += [f"  {d.describe()}" for d in regressed[:_MAX_LISTED]]
            if len(regressed) > _MAX_LISTED:
                lines.append(f"  ... and {len(regressed) - _MAX_LISTED} more")
        if self.missing:
            lines.append(f"missing from the current run: {self.missing_text()}")
        if self.improvements:
            lines.append(f"{lower}:")
            lines += [f"  {d.describe()}" for d in self.improvements[:_MAX_LISTED]]
            if len(self.improvements) > _MAX_LISTED:
                lines.append(f"  ... and {len(self.improvements) - _MAX_LISTED} more")
        if self.extra:
            shown = ", ".join(f"{law}/{sig}/{it}" for law, sig, it in self.extra[:_MAX_LISTED])
            more = f" ... and {len(self.extra) - _MAX_LISTED} more" if len(
                self.extra) > _MAX_LISTED else ""
            lines.append(f"not in the baseline (law/signal/iteration): {shown}{more}")
        return "\n".join(lines)


def _ranges(values: list[int]) -> str:
    """``[1, 2, 3, 7, 9, 10]`` -> ``1-3, 7, 9-10``."""
    out: list[str] = []
    start = prev = None
    for v in [*values, None]:
        if v is not None and prev is not None and v == prev + 1:
            prev = v
            continue
        if start is not None:
            out.append(str(start) if start == prev else f"{start}-{prev}")
        start = prev = v
    return ", ".join(out)


# -- reading runs and baselines -------------------------------------------------------


def _as_run(run: RunLike) -> RunData | ExperimentResult:
    if isinstance(run, (RunData, ExperimentResult)):
        return run
    if isinstance(run, (str, os.PathLike)):
        return load_run(run)
    raise TypeError(f"expected a RunData, ExperimentResult or run directory, got {type(run)!r}")


def _run_curves(run: RunData | ExperimentResult) -> tuple[Curves, str, str]:
    """``(curves, run name, run source)`` of a run, in run order."""
    curves: Curves = {}
    if isinstance(run, ExperimentResult):
        for lr in run.laws:
            for m in lr.metrics:
                for sig in m.max_abs_error:
                    curves[(lr.law.name, sig, int(m.iteration))] = {
                        "max_abs_error": float(m.max_abs_error[sig]),
                        "rms_error": float(m.rms_error[sig]),
                    }
        return curves, run.config.name, run.config.source
    for row in run.metrics:
        key = (str(row["law"]), str(row["signal"]), int(row["iteration"]))
        curves[key] = {c: float(row[c]) for c in COLUMNS}
    return curves, str(run.info.get("name", "")), str(run.path)


def _read_policy(path: Path) -> Policy:
    if not path.is_file():
        raise RegressionError(f"{path}: missing baseline policy file")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise RegressionError(f"{path}: malformed JSON: {exc}") from None
    if not isinstance(data, dict):
        raise RegressionError(f"{path}: expected a JSON object, got {type(data).__name__}")
    if data.get("format") != FORMAT:
        raise RegressionError(
            f"{path}: unknown baseline format: expected {FORMAT!r}, got {data.get('format')!r}"
        )
    unknown = sorted(set(data) - {"format", "rtol", "atol", "columns", "run",
                                  "accept_improvements"})
    if unknown:
        raise RegressionError(f"{path}: unknown keys {unknown}")
    run = data.get("run", {})
    columns = data.get("columns", list(COLUMNS))
    if not isinstance(run, dict) or not isinstance(columns, list):
        raise RegressionError(f"{path}: expected 'run' an object and 'columns' a list")
    try:
        return Policy(
            rtol=data.get("rtol", DEFAULT_RTOL),
            atol=data.get("atol", DEFAULT_ATOL),
            columns=tuple(columns),
            run_name=str(run.get("name", "")),
            run_source=str(run.get("source", "")),
            accept_improvements=data.get("accept_improvements", False),
        )
    except RegressionError as exc:
        raise RegressionError(f"{path}: {exc}") from None


def _read_curves(path: Path) -> Curves:
    if not path.is_file():
        raise RegressionError(f"{path}: missing baseline curves file")
    curves: Curves = {}
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            reader = csv.reader(fh)
            header = next(reader, None)
            if header != HEADER:
                raise RegressionError(f"{path}: bad header: expected {HEADER}, got {header}")
            for lineno, row in enumerate(reader, start=2):
                if not row:
                    continue
                if len(row) != len(HEADER):
                    raise RegressionError(
                        f"{path}, line {lineno}: expected {len(HEADER)} fields, got {len(row)}"
                    )
                law, iteration, signal, *values = row
                try:
                    key = (law, signal, int(iteration))
                    numbers = [float(v) for v in values]
                except ValueError as exc:
                    raise RegressionError(
                        f"{path}, line {lineno}: non-numeric value: {exc}"
                    ) from None
                if any(math.isnan(v) for v in numbers):
                    raise RegressionError(f"{path}, line {lineno}: NaN in the baseline")
                if key in curves:
                    raise RegressionError(f"{path}, line {lineno}: duplicate row for {key}")
                curves[key] = dict(zip(COLUMNS, numbers, strict=True))
    except (csv.Error, UnicodeDecodeError) as exc:
        raise RegressionError(f"{path}: malformed CSV: {exc}") from None
    if not curves:
        raise RegressionError(f"{path}: no rows")
    return curves


def load_baseline(baseline_dir: str | Path) -> tuple[Policy, Curves]:
    """Read ``policy.json`` and ``curves.csv`` of ``baseline_dir``.

    Raises
    ------
    RegressionError
        If the directory or a file is missing or malformed (naming the file).
    """
    root = Path(baseline_dir)
    if not root.is_dir():
        raise RegressionError(
            f"{root}: no baseline directory; create it with "
            f"`ilc-cosim baseline save RUN_DIR {root}` or ILC_REGEN_BASELINES=1"
        )
    return _read_policy(root / POLICY_FILE), _read_curves(root / CURVES_FILE)


# -- saving and checking -------------------------------------------------------------


def save_baseline(
    run: RunLike,
    baseline_dir: str | Path,
    *,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    columns: Sequence[str] = COLUMNS,
    accept_improvements: bool = False,
) -> Path:
    """Write the baseline of ``run`` (``curves.csv`` and ``policy.json``) atomically.

    Parameters
    ----------
    run : RunData, ExperimentResult or path of a run directory
    baseline_dir : path
        Created if needed; existing baseline files are replaced.
    rtol, atol : float
        Tolerances stored in ``policy.json`` (``atol`` in signal units).
    columns : sequence of str
        Columns the check compares.
    accept_improvements : bool
        Store a one-sided policy (values below the band pass); default two-sided.

    Returns
    -------
    Path
        ``baseline_dir``.
    """
    policy = Policy(rtol=rtol, atol=atol, columns=tuple(columns),
                    accept_improvements=accept_improvements)
    curves, name, source = _run_curves(_as_run(run))
    if not curves:
        raise RegressionError("the run holds no metrics; nothing to save as a baseline")
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(HEADER)
    for (law, signal, iteration), values in curves.items():
        writer.writerow([law, iteration, signal, *(repr(values[c]) for c in COLUMNS)])
    policy_json = {
        "format": FORMAT,
        "rtol": float(policy.rtol),
        "atol": float(policy.atol),
        "columns": list(policy.columns),
        "accept_improvements": policy.accept_improvements,
        "run": {"name": name, "source": source},
    }
    root = Path(baseline_dir)
    atomic_write_text(root / CURVES_FILE, buf.getvalue())
    atomic_write_text(root / POLICY_FILE, json.dumps(policy_json, indent=2) + "\n")
    return root


def check_baseline(
    run: RunLike,
    baseline_dir: str | Path,
    *,
    rtol: float | None = None,
    atol: float | None = None,
    accept_improvements: bool | None = None,
) -> CheckResult:
    """Compare the error curves of ``run`` against the baseline in ``baseline_dir``.

    Parameters
    ----------
    run : RunData, ExperimentResult or path of a run directory
    baseline_dir : path
    rtol, atol : float, optional
        Override the tolerances of ``policy.json``.
    accept_improvements : bool, optional
        Override the policy's ``accept_improvements`` (default two-sided).

    Raises
    ------
    RegressionError
        If the baseline is missing or malformed.
    """
    root = Path(baseline_dir)
    policy, base = load_baseline(root)
    overrides = {k: v for k, v in (("rtol", rtol), ("atol", atol),
                                   ("accept_improvements", accept_improvements))
                 if v is not None}
    if overrides:
        policy = replace(policy, **overrides)
    current, _, _ = _run_curves(_as_run(run))
    failures: list[Deviation] = []
    improvements: list[Deviation] = []
    missing: list[Deviation] = []
    n_checked = 0
    for key, values in base.items():
        now = current.get(key)
        for column in policy.columns:
            b = values[column]
            limit = policy.limit(b)
            if now is None:
                missing.append(Deviation(*key, column, b, math.nan, limit, missing=True))
                continue
            n_checked += 1
            c = now[column]
            if not c <= limit:  # also catches NaN
                failures.append(Deviation(*key, column, b, c, limit))
            elif c < policy.lower(b):
                below = Deviation(*key, column, b, c, limit, below=True)
                improvements.append(below)
                if not policy.accept_improvements:
                    failures.append(below)
    extra = tuple(k for k in current if k not in base)
    return CheckResult(root, policy, tuple(failures), tuple(improvements), extra, n_checked,
                       base, current, tuple(missing))


# -- plotting ------------------------------------------------------------------------


def plot_check(result: CheckResult, out_png: str | Path) -> Path:
    """Plot baseline (dashed) and current (solid) curves per law and signal on a log scale,
    with failures marked by red crosses; write the PNG atomically.

    Returns
    -------
    Path
        ``out_png``.
    """
    try:
        from matplotlib.figure import Figure
    except ImportError as exc:  # pragma: no cover - matplotlib is a dependency
        raise ImportError("plot_check needs matplotlib: pip install matplotlib") from exc

    pairs = list(dict.fromkeys((law, sig) for law, sig, _ in [*result.baseline, *result.current]))
    columns = result.policy.columns
    nrows = max(len(pairs), 1)
    fig = Figure(figsize=(4.5 * len(columns), 2.6 * nrows), layout="constrained")
    axes = fig.subplots(nrows, len(columns), squeeze=False)
    failed = {(d.law, d.signal, d.iteration, d.column): d
              for d in (*result.failures, *result.missing)}
    for row, (law, sig) in enumerate(pairs):
        for col, column in enumerate(columns):
            ax = axes[row][col]
            for curves, style, label in ((result.current, "-", "current"),
                                         (result.baseline, "k--", "baseline")):
                pts = sorted((k[2], v[column]) for k, v in curves.items() if k[:2] == (law, sig))
                if pts:
                    ax.plot(*zip(*pts, strict=True), style, marker=".", label=label, lw=1.2)
            bad = [(d.iteration, d.baseline if d.missing else d.current)
                   for (lw, sg, _, cl), d in failed.items() if (lw, sg, cl) == (law, sig, column)]
            if bad:
                ax.plot(*zip(*bad, strict=True), "x", color="red", markersize=9, mew=2,
                        label="failed", linestyle="none")
            ax.set_yscale("log")
            ax.set_title(f"{law} / {sig}: {column}", fontsize=9)
            ax.set_xlabel("iteration")
            ax.legend(fontsize=7)
    fig.suptitle(f"baseline check {'passed' if result.ok else 'FAILED'}: {result.baseline_dir}",
                 fontsize=10)
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    return out


# -- CLI helpers ---------------------------------------------------------------------


def baseline_main_save(
    run_dir: str | Path, baseline_dir: str | Path, rtol: float | None, atol: float | None,
    overwrite: bool = True,
) -> int:
    """``ilc-cosim baseline save``: write the baseline of ``run_dir``; return 0.

    Raises
    ------
    RegressionError, ConfigError
        For a bad run directory or tolerances, or (without ``overwrite``) a baseline
        already in ``baseline_dir`` (the CLI maps them to exit code 2).
    """
    taken = [Path(baseline_dir) / f for f in (CURVES_FILE, POLICY_FILE)
             if (Path(baseline_dir) / f).exists()]
    if taken and not overwrite:
        raise RegressionError(f"{taken[0]}: exists; pass --overwrite to replace the baseline")
    kwargs: dict[str, Any] = {k: v for k, v in (("rtol", rtol), ("atol", atol)) if v is not None}
    out = save_baseline(load_run(run_dir), baseline_dir, **kwargs)
    print(f"baseline written to {out}")
    return 0


def baseline_main_check(
    run_dir: str | Path,
    baseline_dir: str | Path,
    rtol: float | None,
    atol: float | None,
    plot: Path | None,
    accept_improvements: bool | None = None,
) -> int:
    """``ilc-cosim baseline check``: print the summary; return 0 on pass, 1 on regression
    (a change in either direction, unless ``accept_improvements``).

    Raises
    ------
    RegressionError, ConfigError
        For a missing or malformed baseline or run directory (exit code 2 in the CLI).
    """
    result = check_baseline(load_run(run_dir), baseline_dir, rtol=rtol, atol=atol,
                            accept_improvements=accept_improvements)
    print(result.summary())
    if plot is not None:
        print(f"plot written to {plot_check(result, plot)}")
    return 0 if result.ok else 1
