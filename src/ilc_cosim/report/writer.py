"""Write the HTML (self-contained: figures inline as base64 PNG) and PDF reports."""

from __future__ import annotations

import base64
import html
from collections.abc import Sequence
from pathlib import Path

from ilc_cosim.atomic import atomic_path, atomic_write_bytes, atomic_write_text
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.report.content import ReportContent, report_content
from ilc_cosim.report.figures import FIGURE_TITLES, paper_figures
from ilc_cosim.report.learning_figure import LEARNING_TITLE, learning_rate_figure
from ilc_cosim.report.sweep_section import sweep_report_section
from ilc_cosim.results.run_store import RunData

__all__ = ["write_report", "write_sweep_report", "render_html", "render_pdf", "REPORT_DATA"]

#: Files of the run copied into ``<report>/data/``: what the report was made from.
REPORT_DATA = ("metrics.csv", "inputs.csv", "run.json", "analysis.json", "claim.json")

_CSS = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}
table{border-collapse:collapse;margin:0.5em 0 1.5em}td,th{border:1px solid #bbb;
padding:3px 8px;font-size:13px;text-align:left}th{background:#eee}img{max-width:100%}
.warn{background:#fff4d6;border-left:4px solid #e0a800;padding:4px 8px;font-size:13px}"""


def figure_title(key: str) -> str:
    """Caption of the figure ``key`` (analysis figures are named ``analysis_<law>``)."""
    if key.startswith("analysis_"):
        return (f"Convergence analysis of law {key[len('analysis_'):]}: the transient "
                "amplification ||T^k|| over the trials, and the learning map's per-trial "
                "factor over frequency")
    if key == "learning_rate":
        return LEARNING_TITLE
    return FIGURE_TITLES.get(key, key)


def render_html(content: ReportContent, figures: dict[str, Path]) -> str:
    """The report as one HTML document with every figure inline."""
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>"
             f"{html.escape(content.title)}</title><style>{_CSS}</style></head><body>",
             f"<h1>{html.escape(content.title)}</h1>"]
    parts += [f"<p>{html.escape(line)}</p>" for line in content.summary]
    if content.warnings:
        parts.append("<h2>Warnings raised by the run</h2>")
        parts += [f"<p class='warn'>{html.escape(w)}</p>" for w in content.warnings]
    for heading, header, rows in content.tables:
        parts.append(f"<h2>{html.escape(heading)}</h2><table><tr>"
                     + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>")
        for row in rows:
            parts.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>")
        parts.append("</table>")
    parts.append("<h2>Figures</h2>")
    for key, path in figures.items():
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        title = html.escape(figure_title(key))
        parts.append(f"<figure id='fig-{key}'><img alt='{title}' "
                     f"src='data:image/png;base64,{data}'><figcaption>{title}</figcaption>"
                     "</figure>")
    parts.append("</body></html>")
    return "\n".join(parts)


def render_pdf(content: ReportContent, figures: dict[str, Path], path: Path) -> None:
    """The report as a PDF: text pages with the tables, then one page per figure."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.image as mpimg
    import matplotlib.pyplot as plt
    from matplotlib.backends.backend_pdf import PdfPages

    lines = [content.title, ""] + content.summary + [""]
    if content.warnings:
        lines += ["Warnings raised by the run:"] + [f"  {w}" for w in content.warnings] + [""]
    for heading, header, rows in content.tables:
        lines += [heading, "  " + " | ".join(header)]
        lines += ["  " + " | ".join(row) for row in rows] + [""]
    wrapped: list[str] = []
    for line in lines:
        while len(line) > 110:
            wrapped.append(line[:110])
            line = "    " + line[110:]
        wrapped.append(line)
    with atomic_path(path) as tmp, PdfPages(tmp) as pdf:
        per_page = 60
        for start in range(0, len(wrapped), per_page):
            fig = plt.figure(figsize=(8.27, 11.69))
            fig.text(0.05, 0.97, "\n".join(wrapped[start:start + per_page]), va="top",
                     family="monospace", fontsize=7)
            pdf.savefig(fig)
            plt.close(fig)
        for key, png in figures.items():
            fig = plt.figure(figsize=(11.69, 8.27))
            ax = fig.add_axes([0.02, 0.02, 0.96, 0.9])
            ax.imshow(mpimg.imread(png))
            ax.axis("off")
            fig.suptitle(figure_title(key), fontsize=11)
            pdf.savefig(fig)
            plt.close(fig)


def write_report(
    run: RunData, out_dir: str | Path, *, formats: Sequence[str] = ("html", "pdf")
) -> list[Path]:
    """Write the figures (PNG) and the report in ``formats`` into ``out_dir``, and the
    tables the report was made from (``metrics.csv``, ``inputs.csv``, ``run.json``,
    ``analysis.json`` if any) into ``out_dir/data/``, so a report can be checked against
    a fresh run.

    Returns
    -------
    list of Path
        The report files written (``report.html``, ``report.pdf``).
    """
    unknown = [f for f in formats if f not in ("html", "pdf")]
    if unknown:
        raise ConfigError(f"report format: expected html or pdf, got {unknown[0]!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figures = paper_figures(run, out)
    learning = learning_rate_figure(run, out / "learning_rate.png")
    if learning is not None:
        figures["learning_rate"] = learning
    for png in sorted(run.path.glob("analysis_*.png")):
        copy = out / png.name
        if copy.resolve() != png.resolve():
            atomic_write_bytes(copy, png.read_bytes())
        figures[png.stem] = copy
    for name in REPORT_DATA:
        src = run.path / name
        if src.is_file() and (out / "data" / name).resolve() != src.resolve():
            atomic_write_bytes(out / "data" / name, src.read_bytes())
    return _write_formats(report_content(run), figures, out, formats)


def _write_formats(
    content: ReportContent, figures: dict[str, Path], out: Path, formats: Sequence[str]
) -> list[Path]:
    written = []
    if "html" in formats:
        atomic_write_text(out / "report.html", render_html(content, figures))
        written.append(out / "report.html")
    if "pdf" in formats:
        render_pdf(content, figures, out / "report.pdf")
        written.append(out / "report.pdf")
    return written


def write_sweep_report(
    sweep_dir: str | Path, *, formats: Sequence[str] = ("html", "pdf")
) -> list[Path]:
    """Write ``report.html`` / ``report.pdf`` of a sweep directory (its summary tables and
    figures, see :func:`~ilc_cosim.report.sweep_section.sweep_report_section`) into it."""
    out = Path(sweep_dir)
    tables, figure_paths = sweep_report_section(out)
    content = ReportContent(
        title=f"ilc-cosim sweep report: {out.name}",
        summary=[f"Sweep directory: {out}", "Per-point results: points/*.json; table: "
                 "summary.csv"],
        tables=tables,
        warnings=[],
    )
    return _write_formats(content, {p.stem: p for p in figure_paths}, out, formats)
