"""Summary of a sweep directory: ``summary.csv``; reads point files only.

* ``summary.csv`` — one row per point and law: index, point status, law, law status,
  iterations, iterations to tolerance, final max |e| over tracked signals and per
  signal, and the value of every swept quantity.

The figures of a sweep (final error and trials to tolerance against each swept quantity,
the win map of two laws) are drawn by the report (:mod:`ilc_cosim.report.sweep_figures`).
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from ilc_cosim.atomic import atomic_write_text
from ilc_cosim.sweep.store import load_points

__all__ = ["write_summary", "summary_table", "sweep_meta", "format_value", "SWEEP_FIGURES"]

#: the figures of a sweep report (written by the report into its directory)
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


def write_summary(out_dir: str | Path) -> list[Path]:
    """Write ``summary.csv`` of ``out_dir``; return the paths written. (The figures are
    the report's: :func:`ilc_cosim.report.write_sweep_report`.)"""
    out_dir = Path(out_dir)
    header, rows = summary_table(out_dir)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows([["" if v is None else v for v in r] for r in rows])
    atomic_write_text(out_dir / "summary.csv", buf.getvalue())
    return [out_dir / "summary.csv"]


def format_value(v: object) -> str:
    if v is None or v == "":
        return "-"
    if isinstance(v, float):
        return f"{v:.3e}" if v and (abs(v) < 1e-2 or abs(v) >= 1e4) else f"{v:.4g}"
    return str(v)
