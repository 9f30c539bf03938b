"""The report of a run directory as one :class:`~ilc_cosim.report.document.Document`:
summary, experiment, learning laws (as equations), results, convergence analysis, the
paper's claim and provenance. Everything is read from the run directory (run.json, the
metric tables, run.h5, analysis.json, claim.json); nothing is recomputed."""

from __future__ import annotations

import json

from ilc_cosim.exceptions import ConfigError
from ilc_cosim.report.document import (
    Bullets,
    Callout,
    Document,
    Equation,
    FigureBlock,
    Heading,
    Paragraph,
    blocks,
)
from ilc_cosim.report.equations import law_equations, where_text
from ilc_cosim.report.figures import ReportFigure, build_figures
from ilc_cosim.report.formatting import fmt
from ilc_cosim.report.summary import summary_blocks
from ilc_cosim.report.tables import (
    analysis_table,
    claim_table,
    error_table,
    law_table,
    parameter_table,
    reference_table,
    verdict_table,
)
from ilc_cosim.results.run_data import RunData

__all__ = ["report_document", "report_content", "read_claim"]


def read_claim(run: RunData) -> dict | None:
    """The content of the run's claim.json (``ilc-cosim run --claim``), or None.

    Raises
    ------
    ConfigError
        If the file is malformed (naming it).
    """
    path = run.path / "claim.json"
    if not path.is_file():
        return None
    try:
        claim = json.loads(path.read_text(encoding="utf-8"))
    except ValueError as exc:
        raise ConfigError(f"{path}: malformed claim file: {exc}") from None
    if not isinstance(claim, dict) or not isinstance(claim.get("rows"), list):
        raise ConfigError(f"{path}: expected a JSON object with a list 'rows'")
    return claim


def _figure(figures: dict[str, ReportFigure], key: str) -> FigureBlock | None:
    f = figures.get(key)
    return None if f is None else FigureBlock(f.key, f.title, f.caption, f.figure)


def _experiment_blocks(run: RunData) -> list:
    info, cfg = run.info, run.info["config"]
    plant = info["plant"]
    trial = cfg["trial"]
    text = (f"The plant is {plant.get('kind')} {plant.get('model')}: inputs "
            f"{', '.join(info['signals']['inputs'])}; tracked outputs "
            f"{', '.join(info['signals']['tracked'])}"
            + (f"; monitored {', '.join(info['signals']['monitor'])}"
               if info["signals"]["monitor"] else "")
            + f". Each trial lasts {fmt(float(trial['duration']))} s, sampled every "
            f"{fmt(float(trial['step']))} s; the experiment allows {cfg['iterations']} "
            "trials per law" + (f" and stops a law at max |e| ≤ {fmt(cfg['stop']['tolerance'])}"
                                if cfg["stop"].get("tolerance") is not None else "") + ".")
    return [Heading("Experiment"), Paragraph(text), reference_table(run), parameter_table(run)]


def _law_blocks(run: RunData) -> list:
    out: list = [Heading("Learning laws"),
                 Paragraph("Each law updates the input of trial k + 1 from trial k; in the "
                           "current-trial mode the error of the running trial acts at once "
                           "(the paper's law). " + where_text())]
    n = 0
    for law in run.info["laws"]:
        eqs, kind = law_equations(law)
        out.append(Paragraph(f"**{law['name']}**: {kind}."))
        for tex in eqs:
            n += 1
            out.append(Equation(tex, f"({n})"))
    out.append(law_table(run))
    return out


def _results_blocks(run: RunData, figures: dict[str, ReportFigure]) -> list:
    return [Heading("Results"), error_table(run), verdict_table(run),
            *(_figure(figures, k) for k in ("error_curves", "tracking", "error_time",
                                             "tip_path", "tip_error", "gains", "peak_input"))]


def _analysis_blocks(run: RunData, figures: dict[str, ReportFigure]) -> list:
    table = analysis_table(run)
    learning = _figure(figures, "learning_rate")
    if table is None and learning is None:
        return []
    out: list = [Heading("Convergence analysis")]
    if table is not None:
        out += [Paragraph("The whole learning law (Q-filter, forgetting, lead, stored or "
                          "unstored feedback) is linearised along the reference into one "
                          "linear map T of the stored input from trial to trial; its norms "
                          "and powers say whether and how fast learning contracts."), table]
        texts = [f"**{a['law']}**: {a['verdict_text']}"
                 for a in (run.analysis() or {})["laws"].values() if a.get("verdict_text")]
        if texts:
            out.append(Bullets(tuple(texts)))
        out.append(_figure(figures, "analysis"))
    out.append(learning)
    if "bandwidth" in figures:
        out.append(_figure(figures, "bandwidth"))
    return out


def _claim_blocks(claim: dict | None) -> list:
    table = claim_table(claim)
    if table is None:
        return []
    return [Heading("The paper's claim"),
            Paragraph("The paper claims that the self-learning law is faster and more "
                      "accurate than fixed-gain PD-ILC. Each row compares the two laws under "
                      "one protocol: (a) equal gains at zero error, (b) equal peak torque in "
                      "trial 1, (c) the best of each over a range of proportional gains under "
                      "a torque cap."), table]


def _provenance_blocks(run: RunData) -> list:
    info = run.info
    plant = info["plant"]
    items = [f"created {info.get('created', '-')}; run directory format {info.get('format')}",
             f"experiment source: {info.get('source', '-')}"]
    if plant.get("kind") == "fmu":
        items.append(f"FMU {plant.get('fmu')} (FMI {plant.get('fmi_version')}), sha256 "
                     f"{plant.get('sha256')}")
    items.append("versions: " + ", ".join(f"{k} {v}" for k, v in info["versions"].items()))
    items.append("data: the tables this report was made from are in data/ beside it "
                 "(metrics.csv, inputs.csv, run.json, analysis.json, claim.json)")
    out: list = [Heading("Provenance"), Bullets(tuple(items))]
    if info.get("warnings"):
        out.append(Callout("Warnings as the run recorded them", tuple(info["warnings"]), "note"))
    return out


def report_document(run: RunData) -> Document:
    """The report of ``run`` as one document (rendered to HTML and PDF alike)."""
    claim = read_claim(run)
    figures = {f.key: f for f in build_figures(run)}
    info = run.info
    return Document(
        title=f"ilc-cosim report: {info['name']}",
        subtitle=(f"Iterative learning control by co-simulation; run of "
                  f"{str(info.get('created', ''))[:10]}"),
        blocks=blocks(
            Heading("Summary"), summary_blocks(run, claim),
            _experiment_blocks(run), _law_blocks(run), _results_blocks(run, figures),
            _analysis_blocks(run, figures), _claim_blocks(claim), _provenance_blocks(run),
        ),
    )


#: the former name
report_content = report_document
