"""Write the reports: the document of a run (or sweep) rendered to HTML and to PDF, its
figures as PNG files beside them, and the tables it was made from in ``data/``."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from ilc_cosim.atomic import atomic_write_bytes, atomic_write_text
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.report.content import report_document
from ilc_cosim.report.document import Document
from ilc_cosim.report.html_render import render_html
from ilc_cosim.report.pdf_render import render_pdf
from ilc_cosim.report.style import save_figure
from ilc_cosim.results.run_data import RunData

__all__ = ["write_report", "write_sweep_report", "write_document", "REPORT_DATA",
           "REPORT_FORMATS"]

#: Files of the run copied into ``<report>/data/``: what the report was made from.
REPORT_DATA = ("metrics.csv", "inputs.csv", "run.json", "analysis.json", "claim.json",
               "bandwidth.json")
REPORT_FORMATS = ("html", "pdf")


def _check_formats(formats: Sequence[str]) -> None:
    unknown = [f for f in formats if f not in REPORT_FORMATS]
    if unknown:
        raise ConfigError(f"report format: expected html or pdf, got {unknown[0]!r}")


def write_document(doc: Document, out_dir: str | Path,
                   formats: Sequence[str] = REPORT_FORMATS) -> list[Path]:
    """Write ``doc`` into ``out_dir``: every figure as ``<key>.png`` and the report as
    ``report.html`` / ``report.pdf`` (those in ``formats``).

    Returns
    -------
    list of Path
        The report files written.
    """
    _check_formats(formats)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for f in doc.figures:
        save_figure(f.figure, out / f"{f.key}.png")
    written = []
    if "html" in formats:
        atomic_write_text(out / "report.html", render_html(doc))
        written.append(out / "report.html")
    if "pdf" in formats:
        written.append(render_pdf(doc, out / "report.pdf"))
    return written


def write_report(
    run: RunData, out_dir: str | Path, *, formats: Sequence[str] = REPORT_FORMATS
) -> list[Path]:
    """Write the report of ``run`` into ``out_dir``: ``report.html`` and ``report.pdf``
    (those in ``formats``), its figures as PNG, and the tables it was made from
    (``metrics.csv``, ``inputs.csv``, ``run.json``, ``analysis.json``, ``claim.json``, those
    the run has) into ``out_dir/data/``, so a report can be checked against a fresh run.

    Returns
    -------
    list of Path
        The report files written (``report.html``, ``report.pdf``).

    Raises
    ------
    ConfigError
        For an unknown format or a malformed file of the run (naming it).
    """
    _check_formats(formats)
    out = Path(out_dir)
    written = write_document(report_document(run), out, formats)
    for name in REPORT_DATA:
        src = run.path / name
        if src.is_file() and (out / "data" / name).resolve() != src.resolve():
            atomic_write_bytes(out / "data" / name, src.read_bytes())
    return written


def write_sweep_report(
    sweep_dir: str | Path, *, formats: Sequence[str] = REPORT_FORMATS,
    out_dir: str | Path | None = None,
) -> list[Path]:
    """Write the report of a sweep directory (its outcome, the points, and the figures of
    :mod:`~ilc_cosim.report.sweep_section`) into ``out_dir`` (default: the sweep
    directory itself)."""
    from ilc_cosim.report.sweep_section import sweep_document

    _check_formats(formats)
    return write_document(sweep_document(sweep_dir), Path(out_dir or sweep_dir), formats)
