"""The report of a sweep directory as a :class:`~ilc_cosim.report.document.Document`: the
outcome, one sentence and figure per view of the results, and the points table. Read from
the point files and ``summary.csv`` (written if missing); nothing is recomputed."""

from __future__ import annotations

from pathlib import Path

from ilc_cosim.report.document import Document, FigureBlock, Heading, Paragraph, Table, blocks
from ilc_cosim.report.formatting import fmt
from ilc_cosim.report.style import pretty_unit
from ilc_cosim.report.sweep_figures import (
    SweepTable,
    final_error_figure,
    laws_pair,
    quantity_label,
    tolerance_figure,
    win_map_figure,
)
from ilc_cosim.sweep.store import load_points
from ilc_cosim.sweep.summary import summary_table, sweep_meta, write_summary

__all__ = ["sweep_document", "sweep_table"]


def sweep_table(out_dir: str | Path) -> SweepTable:
    """The summary table of the sweep in ``out_dir``, with its labels, laws and units."""
    out_dir = Path(out_dir)
    if not (out_dir / "summary.csv").exists():
        write_summary(out_dir)
    header, rows = summary_table(out_dir)
    units: dict[str, str] = {}
    for p in load_points(out_dir):
        for lr in (p.get("laws") or {}).values():
            units.update({k: v for k, v in (lr.get("units") or {}).items() if v})
        if units:
            break
    return SweepTable(header, rows, sweep_meta(out_dir), units)


def _outcome(st: SweepTable, out_dir: Path) -> Table:
    h = st.header
    counts: dict[str, int] = {}
    seen = set()
    for r in st.rows:
        if r[0] not in seen:
            seen.add(r[0])
            counts[r[h.index("status")]] = counts.get(r[h.index("status")], 0) + 1
    meta = st.meta
    return Table("sweep-outcome", "Sweep outcome (points; a point holds one run of every law)",
                 ("sweep", "points", "ok", "diverged", "failed", "seed"),
                 ((str(meta.get("name", out_dir.name)), str(meta.get("n_points", len(seen))),
                   *(str(counts.get(s, 0)) for s in ("ok", "diverged", "failed")),
                   str(meta.get("seed", "-"))),), align=("l", "r", "r", "r", "r", "r"))


def _points(st: SweepTable) -> Table:
    h = st.header
    unit = pretty_unit(st.error_unit)
    cols = ["index", "law", "law_status", "iterations", "iterations_to_tolerance",
            "final_max_tracked_error", *st.labels]
    names = ["point", "law", "outcome", "trials", "trials to tolerance",
             "final max |e|" + ("" if unit == "-" else f" ({unit})"),
             *(quantity_label(lab) for lab in st.labels)]
    ended = ("iteration_limit", "converged")  # their reason repeats the outcome
    reasons = any(r[h.index("reason")] and r[h.index("law_status")] not in ended
                  for r in st.rows)
    if reasons:
        cols.append("reason")
        names.append("reason")
    rows = []
    for r in st.rows:
        cells = []
        for c in cols:
            v = r[h.index(c)]
            if c == "iterations_to_tolerance" and v in (None, "") and st.tolerance is not None:
                cells.append("not reached")
            elif c == "reason" and r[h.index("law_status")] in ended:
                cells.append("-")
            else:
                cells.append(fmt(v) if isinstance(v, float) else ("-" if v in (None, "")
                                                                   else str(v)))
        rows.append(tuple(c.replace("_", " ") if cols[j] == "law_status" else c
                          for j, c in enumerate(cells)))
    return Table("sweep-points", "Sweep points, one row per point and law (per-signal final "
                 "errors: summary.csv)", tuple(names), tuple(rows))


def sweep_document(out_dir: str | Path) -> Document:
    """The report of the sweep in ``out_dir``."""
    out_dir = Path(out_dir)
    st = sweep_table(out_dir)
    meta = st.meta
    unit = pretty_unit(st.error_unit)
    tol = (f"{st.tolerance:g}" + ("" if unit == "-" else f" {unit}")) if st.tolerance else None
    swept = ", ".join(quantity_label(lab) for lab in st.labels) or "nothing"
    intro = (f"Sweep **{meta.get('name', out_dir.name)}**"
             + (f" ({meta['description'].strip().rstrip('.')})" if meta.get("description")
                else "")
             + f": {meta.get('n_points', '?')} points over {swept}; laws "
             f"{', '.join(st.laws)}; base experiment {meta.get('base_source', '-')}."
             + (f" Tolerance: max |e| ≤ {tol}." if tol else ""))
    figs = []
    fig = final_error_figure(st)
    if fig is not None:
        figs.append(FigureBlock(
            "final_error", "Final error against each swept quantity",
            "The largest tracking error of the last trial at each point, per law (colour and "
            "marker), log scale. A law whose points lie lower ends closer to the reference; a "
            "point at the top edge (open triangle) diverged or failed.", fig))
    fig = tolerance_figure(st)
    if fig is not None:
        figs.append(FigureBlock(
            "iterations_to_tolerance", "Trials to the tolerance",
            f"How many trials each law needed until max |e| ≤ {tol}, at each point. Fewer is "
            "faster; open markers above the dotted line never reached the tolerance within "
            f"the {st.max_trials} trials run (they are not dropped).", fig))
    fig = win_map_figure(st)
    if fig is not None:
        a, b = laws_pair(st.laws) or ("", "")
        figs.append(FigureBlock(
            "win_map", f"Where {a} beats {b}",
            f"At each point, log10 of the final error of {a} divided by that of {b}: blue "
            f"(below 0) where {a} ends with the smaller error, red where {b} does, white "
            "where they tie; a diverged law counts as infinitely worse (clipped to ±3).", fig))
    return Document(
        title=f"ilc-cosim sweep report: {meta.get('name', out_dir.name)}",
        subtitle=f"Sweep directory {out_dir}; per-point results in points/*.json, the table "
                 "in summary.csv",
        blocks=blocks(Heading("Summary"), Paragraph(intro, "lead"), _outcome(st, out_dir),
                      Heading("Results"), figs, Heading("Points"), _points(st)),
    )
