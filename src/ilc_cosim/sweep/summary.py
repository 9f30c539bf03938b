"""Summary of a sweep directory: ``summary.csv`` and figures; reads point files only.

* ``summary.csv`` — one row per point and law: index, point status, law, law status,
  iterations, iterations to tolerance, final max |e| over tracked signals and per
  signal, and the value of every swept quantity;
* ``final_error.png`` — final max |e| against each swept quantity, per law;
* ``iterations_to_tolerance.png`` — the same for iterations to tolerance (when set);
* ``win_map.png`` — log10 of the final-error ratio of two laws (``self_learning`` over
  ``pd`` when both exist) over the first one or two swept quantities: below 0, the first
  law named wins.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from ilc_cosim.atomic import atomic_path, atomic_write_text
from ilc_cosim.sweep.store import load_points

__all__ = ["write_summary", "summary_table", "sweep_meta", "format_value", "SWEEP_FIGURES"]

SWEEP_FIGURES = ("final_error.png", "iterations_to_tolerance.png", "win_map.png")


def sweep_meta(out_dir: Path) -> dict:
    try:
        return json.loads((out_dir / "sweep.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def summary_table(out_dir: str | Path) -> tuple[list[str], list[list[object]]]:
    """Header and rows of ``summary.csv`` (one row per point and law)."""
    out_dir = Path(out_dir)
    meta = sweep_meta(out_dir)
    points = [p for p in load_points(out_dir) if p.get("spec_hash") == meta.get("spec_hash")]
    labels = list(meta.get("labels", []))
    signals: list[str] = []
    for p in points:
        for lr in p.get("laws", {}).values():
            signals += [s for s in lr["final_max_abs_error"] if s not in signals]
    header = ["index", "status", "law", "law_status", "iterations", "iterations_to_tolerance",
              "final_max_tracked_error", *(f"final_{s}" for s in signals), *labels, "reason"]
    rows: list[list[object]] = []
    for p in points:
        values = [p["values"].get(lab) for lab in labels]
        laws = p.get("laws") or {name: None for name in meta.get("laws", ["-"])}
        for name, lr in laws.items():
            if lr is None:
                rows.append([p["index"], p["status"], name, "failed", 0, None, None,
                             *([None] * len(signals)), *values, p["reason"]])
                continue
            rows.append([
                p["index"], p["status"], name, lr["status"], lr["iterations"],
                lr["iterations_to_tolerance"], lr["final_max_tracked_error"],
                *(lr["final_max_abs_error"].get(s) for s in signals), *values, lr["reason"],
            ])
    return header, rows


def _column(header: list[str], rows: list[list[object]], name: str) -> np.ndarray:
    j = header.index(name)
    return np.array([np.nan if r[j] is None else float(r[j]) for r in rows])


def _laws_pair(laws: list[str]) -> tuple[str, str] | None:
    if "pd" in laws and "self_learning" in laws:
        return "self_learning", "pd"
    return (laws[1], laws[0]) if len(laws) >= 2 else None


def _save(fig, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    return path


def _per_label_figure(header, rows, labels, laws, column, ylabel, path, log=True):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.2 * len(labels), 3.4), layout="constrained")
    axes = fig.subplots(1, len(labels), squeeze=False)[0]
    law_col = header.index("law")
    for ax, lab in zip(axes, labels, strict=True):
        for law in laws:
            sel = [r for r in rows if r[law_col] == law]
            x, y = _column(header, sel, lab), _column(header, sel, column)
            y = np.where(np.isfinite(y), y, np.nan)
            ax.plot(x, y, "o", alpha=0.7, label=law)
        ax.set_xlabel(lab)
        ax.set_ylabel(ylabel)
        if log:
            ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    return _save(fig, path)


def _win_map(header, rows, labels, pair, path) -> Path | None:
    from matplotlib.figure import Figure

    a, b = pair
    law_col, idx_col = header.index("law"), header.index("index")
    err = {(r[idx_col], r[law_col]): r for r in rows}
    idx = sorted({r[idx_col] for r in rows})
    if not idx:
        return None

    def final(i, law):
        r = err.get((i, law))
        v = None if r is None else r[header.index("final_max_tracked_error")]
        if r is not None and r[header.index("law_status")] == "diverged":
            return math.inf
        return math.nan if v is None else float(v)

    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.log10(np.array([final(i, a) for i in idx])
                         / np.array([final(i, b) for i in idx]))
    ratio = np.clip(np.nan_to_num(ratio, nan=np.nan, posinf=3.0, neginf=-3.0), -3, 3)
    fig = Figure(figsize=(5.2, 4.0), layout="constrained")
    ax = fig.subplots()
    first = {r[idx_col]: r for r in rows}
    xs = np.array([_column(header, [first[i]], labels[0])[0] for i in idx])
    if len(labels) >= 2:
        ys = np.array([_column(header, [first[i]], labels[1])[0] for i in idx])
        lim = max(float(np.nanmax(np.abs(ratio))) if np.isfinite(ratio).any() else 1.0, 1e-3)
        sc = ax.scatter(xs, ys, c=ratio, cmap="RdBu_r", vmin=-lim, vmax=lim, s=60)
        fig.colorbar(sc, ax=ax, label=f"log10(final max|e| {a} / {b})")
        ax.set_ylabel(labels[1])
    else:
        ax.axhline(0.0, color="k", lw=0.8)
        ax.plot(xs, ratio, "o")
        ax.set_ylabel(f"log10(final max|e| {a} / {b})")
    ax.set_xlabel(labels[0])
    ax.set_title(f"where {a} beats {b} (< 0, blue)", fontsize=10)
    ax.grid(True, alpha=0.3)
    return _save(fig, path)


def write_summary(out_dir: str | Path) -> list[Path]:
    """Write ``summary.csv`` and the figures of ``out_dir``; return the paths written."""
    out_dir = Path(out_dir)
    header, rows = summary_table(out_dir)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows([["" if v is None else v for v in r] for r in rows])
    atomic_write_text(out_dir / "summary.csv", buf.getvalue())
    written = [out_dir / "summary.csv"]
    meta = sweep_meta(out_dir)
    labels = [lab for lab in meta.get("labels", []) if lab in header]
    laws = list(meta.get("laws", []))
    if not rows or not labels:
        return written
    written.append(_per_label_figure(header, rows, labels, laws, "final_max_tracked_error",
                                     "final max |e| (tracked)", out_dir / SWEEP_FIGURES[0]))
    if meta.get("tolerance") is not None:
        written.append(_per_label_figure(header, rows, labels, laws, "iterations_to_tolerance",
                                         "iterations to tolerance", out_dir / SWEEP_FIGURES[1],
                                         log=False))
    pair = _laws_pair(laws)
    if pair is not None:
        path = _win_map(header, rows, labels, pair, out_dir / SWEEP_FIGURES[2])
        if path is not None:
            written.append(path)
    return written


def format_value(v: object) -> str:
    if v is None or v == "":
        return "-"
    if isinstance(v, float):
        return f"{v:.3e}" if v and (abs(v) < 1e-2 or abs(v) >= 1e4) else f"{v:.4g}"
    return str(v)
