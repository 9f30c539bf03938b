"""Text and tables of a report, taken from a run directory (nothing is recomputed)."""

from __future__ import annotations

from dataclasses import dataclass

from ilc_cosim.results.run_store import RunData

__all__ = ["ReportContent", "report_content"]


@dataclass(frozen=True)
class ReportContent:
    """Everything a report shows, as plain data: title, sections of (heading, table)."""

    title: str
    summary: list[str]
    tables: list[tuple[str, list[str], list[list[str]]]]
    warnings: list[str]


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, (list, tuple)):
        return ", ".join(_fmt(x) for x in v)
    return str(v)


def report_content(run: RunData) -> ReportContent:
    """Collect the report's text and tables from ``run``."""
    info = run.info
    cfg = info["config"]
    plant = info["plant"]
    summary = [
        f"Experiment: {info['name']} - {info.get('description', '')}",
        f"Created: {info['created']}; source: {info['source']}",
        f"Plant: {plant.get('kind')} {plant.get('model')}"
        + (f", FMU {plant.get('fmu')} (FMI {plant.get('fmi_version')}, sha256 "
           f"{plant.get('sha256')})" if plant.get("kind") == "fmu" else ""),
        f"Trial: {cfg['trial']['duration']} s at {cfg['trial']['step']} s; "
        f"iterations: {cfg['iterations']}",
        "Versions: " + ", ".join(f"{k} {v}" for k, v in info["versions"].items()),
    ]
    tables = []
    params = cfg["plant"].get("parameters") or {}
    tables.append(("Plant parameters set by the experiment (others: model defaults)",
                   ["parameter", "value"], [[k, _fmt(v)] for k, v in params.items()]
                   or [["(none)", ""]]))
    tables.append(("Reference", ["signal", "expression"],
                   [[k, v] for k, v in cfg["reference"]["signals"].items()]))
    law_rows = []
    for law in info["laws"]:
        gains = "; ".join(f"{k} = {_fmt(v)}" for k, v in law["gains"].items())
        law_rows.append([law["name"], law["type"], law["mode"], gains,
                         _fmt(law["forgetting"]), _fmt(law["q_filter"])])
    tables.append(("Learning laws", ["law", "type", "mode", "gains", "forgetting", "Q-filter"],
                   law_rows))
    signals = info["signals"]["tracked"] + info["signals"]["monitor"]
    tol = cfg["stop"].get("tolerance")
    comp = []
    for law in info["laws"]:
        name = law["name"]
        finals = [_fmt(float(run.curve(name, s)[-1])) for s in signals]
        first = [_fmt(float(run.curve(name, s)[0])) for s in signals]
        reach = "-"
        if tol is not None:
            hits = [i + 1 for i, v in enumerate(
                max(run.curve(name, s)[i] for s in info["signals"]["tracked"])
                for i in range(len(run.curve(name, signals[0])))) if v <= tol]
            reach = str(hits[0]) if hits else "not reached"
        comp.append([name, law["verdict"]["status"], str(law["verdict"]["iterations"]),
                     " / ".join(first), " / ".join(finals), reach])
    tables.append((
        "Comparison of the laws (max |e| per signal: " + " / ".join(signals) + ")",
        ["law", "verdict", "trials", "first trial", "final trial",
         f"trials to max|e| <= {tol}" if tol else "trials to tolerance"],
        comp,
    ))
    verdicts = [[law["name"], law["verdict"]["status"], law["verdict"]["reason"]]
                for law in info["laws"]]
    tables.append(("Verdicts", ["law", "status", "reason"], verdicts))
    analysis = run.analysis()
    if analysis:
        rows = []
        for a in analysis["laws"].values():
            tr = a.get("transient") or {}
            rows.append([a["law"], a["mode"], str(a.get("verdict", "-")),
                         _fmt(a["norm_bound"]), _fmt(a.get("growth_rate")),
                         f"{_fmt(tr.get('peak'))} (trial {tr.get('peak_trial', '-')})",
                         _fmt(a.get("asymptotic_rate"))])
        tables.append((
            "Convergence analysis (the whole law linearised along the reference; "
            "||T||_2: largest one-trial factor of the stored-input change; rate: growth "
            "per trial it settles to; peak: largest ||T^k|| over the horizon; symbol: "
            "frozen-time frequency-domain rate)",
            ["law", "mode", "verdict", "||T||_2", "rate / trial", "peak ||T^k||",
             "symbol rate"], rows))
    claim = _claim(run)
    if claim:
        summary.insert(1, _claim_sentence(claim))
        tables.insert(0, (
            "The paper's claim, judged (co-simulated; self-learning vs fixed-gain PD-ILC; "
            "'holds' = self-learning better; errors: max |e| over the joints, rad)",
            ["claim", "protocol", "measure", "pd", "self_learning", "verdict"],
            [[str(r[k]) for k in ("claim", "protocol", "measure", "pd", "self_learning",
                                  "verdict")] for r in claim["rows"]]))
    return ReportContent(
        title=f"ilc-cosim report: {info['name']}",
        summary=summary,
        tables=tables,
        warnings=list(info.get("warnings", [])),
    )


def _claim(run: RunData) -> dict | None:
    import json

    path = run.path / "claim.json"
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except ValueError as exc:
        from ilc_cosim.exceptions import ConfigError

        raise ConfigError(f"{path}: malformed claim file: {exc}") from None


def _claim_sentence(claim: dict) -> str:
    parts = []
    for name in ("faster", "more accurate"):
        rows = [r for r in claim["rows"] if r["claim"] == name]
        holds = sum(r["verdict"] == "holds" for r in rows)
        fails = sum(r["verdict"] == "does not hold" for r in rows)
        parts.append(f'"{name}": holds in {holds}, fails in {fails}, tied in '
                     f"{len(rows) - holds - fails} of {len(rows)} comparisons")
    return "The paper's claim (self-learning PD-ILC is faster and more accurate): " + \
        "; ".join(parts) + " (table below)."
