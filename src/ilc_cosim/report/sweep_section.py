"""The sweep section of a report: the tables and figures a sweep directory holds."""

from __future__ import annotations

from pathlib import Path

from ilc_cosim.sweep.summary import (
    SWEEP_FIGURES,
    format_value,
    summary_table,
    sweep_meta,
    write_summary,
)

__all__ = ["sweep_report_section"]


def sweep_report_section(out_dir: str | Path
                         ) -> tuple[list[tuple[str, list[str], list[list[str]]]], list[Path]]:
    """Tables and figure paths of a sweep, in the report's ``(title, header, rows)`` form.

    Reads ``summary.csv`` and the figures (writing them from the point files if missing).
    """
    out_dir = Path(out_dir)
    if not (out_dir / "summary.csv").exists():
        write_summary(out_dir)
    header, rows = summary_table(out_dir)
    status_col = header.index("status")
    counts: dict[str, int] = {}
    seen = set()
    for r in rows:
        if r[0] not in seen:
            seen.add(r[0])
            counts[r[status_col]] = counts.get(r[status_col], 0) + 1
    meta = sweep_meta(out_dir)
    tables = [
        ("Sweep outcome", ["sweep", "points", "ok", "diverged", "failed", "seed"],
         [[str(meta.get("name", out_dir.name)), str(meta.get("n_points", len(seen))),
           *(str(counts.get(s, 0)) for s in ("ok", "diverged", "failed")),
           str(meta.get("seed", "-"))]]),
        ("Sweep points (per law)", header[:-1], [[format_value(v) for v in r[:-1]] for r in rows]),
    ]
    figures = [out_dir / f for f in SWEEP_FIGURES if (out_dir / f).exists()]
    return tables, figures
