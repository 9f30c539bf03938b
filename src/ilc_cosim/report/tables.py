"""The tables of a run report, from run.json, the metric tables, analysis.json and
claim.json (values are formatted, never recomputed)."""

from __future__ import annotations

from ilc_cosim.report.document import Table
from ilc_cosim.report.formatting import fmt
from ilc_cosim.report.style import pretty_unit, unit_of
from ilc_cosim.results.run_data import RunData

__all__ = ["parameter_table", "reference_table", "law_table", "error_table", "verdict_table",
           "analysis_table", "claim_table", "ANALYSIS_NOTES", "tracked_curve"]


def parameter_table(run: RunData) -> Table:
    """Plant parameters the experiment sets (the others are the model's defaults)."""
    params = run.info["config"]["plant"].get("parameters") or {}
    rows = tuple((k, fmt(v)) for k, v in params.items()) or (("(none)", "-"),)
    return Table("parameters", "Plant parameters set by the experiment (the others are the "
                 "model's defaults)", ("parameter", "value"), rows, align=("l", "r"))


def reference_table(run: RunData) -> Table:
    """The desired trajectory of each signal, as the experiment writes it."""
    rows = tuple((k, pretty_unit(unit_of(run.info, k)), v)
                 for k, v in run.info["config"]["reference"]["signals"].items())
    return Table("reference", "Desired trajectories (t in s)", ("signal", "unit", "expression"),
                 rows, align=("l", "l", "l"))


def _gain_text(gains: dict) -> str:
    return "; ".join(f"{k} = {fmt(v)}" for k, v in gains.items())


def _q_text(q: dict | None) -> str:
    if not q:
        return "none"
    return f"{q.get('method', '')} low-pass, {fmt(q.get('cutoff'))} Hz, order {q.get('order')}"


def law_table(run: RunData) -> Table:
    """Each law's kind, mode, gains, lead, forgetting and Q-filter."""
    names = run.info["signals"]
    units = [pretty_unit(unit_of(run.info, n)) for n in names["inputs"][:1] + names["tracked"][:1]]
    rows = []
    for law in run.info["laws"]:
        gains = _gain_text(law["gains"])
        if law.get("feedback"):
            gains += "; feedback " + _gain_text(law["feedback"])
        rows.append((law["name"], law["type"], law["mode"], gains, str(law.get("lead", 0)),
                     fmt(law["forgetting"]), _q_text(law.get("q_filter"))))
    unit_note = (f"kp in {units[0]}/{units[1]}, kd in {units[0]}·s/{units[1]} (per joint)"
                 if "-" not in units else "gains per tracked signal")
    return Table("laws", f"Learning laws ({unit_note}; lead in samples)",
                 ("law", "type", "mode", "gains", "lead", "forgetting γ", "Q-filter"),
                 tuple(rows), align=("l", "l", "l", "l", "r", "r", "l"))


def tracked_curve(run: RunData, law: str, column: str = "max_abs_error") -> list[float]:
    """``column`` per trial, the largest over the tracked signals."""
    curves = [run.curve(law, s, column) for s in run.info["signals"]["tracked"]]
    return [max(float(c[i]) for c in curves) for i in range(min(len(c) for c in curves))]


def error_table(run: RunData) -> Table:
    """Max |e| in trial 1, in the last trial and the best, and the RMS error of the last
    trial, per law and signal, with units."""
    names = run.info["signals"]
    rows = []
    for law in run.law_names:
        for s in names["tracked"] + names["monitor"]:
            curve = run.curve(law, s)
            if not len(curve):
                continue
            best = int(min(range(len(curve)), key=lambda i: curve[i]))
            rms = run.curve(law, s, "rms_error")
            rows.append((law, s, pretty_unit(unit_of(run.info, s)), fmt(float(curve[0])),
                         fmt(float(curve[-1])), str(len(curve)),
                         f"{fmt(float(curve[best]))} ({best + 1})", fmt(float(rms[-1]))))
    return Table("errors", "Tracking error per law and signal: max |e| over the trial in "
                 "trial 1, in the last trial and at its best (in which trial), and the RMS "
                 "error of the last trial",
                 ("law", "signal", "unit", "max |e|, trial 1", "max |e|, last", "last trial",
                  "best max |e| (trial)", "RMS e, last"), tuple(rows),
                 align=("l", "l", "l", "r", "r", "r", "r", "r"))


def verdict_table(run: RunData) -> Table:
    """How each law's run ended, and in which trial the tolerance was reached."""
    tol = run.info["config"]["stop"].get("tolerance")
    unit = {unit_of(run.info, s) for s in run.info["signals"]["tracked"]}
    unit_text = pretty_unit(unit.pop()) if len(unit) == 1 else ""
    rows = []
    for law in run.info["laws"]:
        reach = "-"
        if tol is not None:
            hits = [i + 1 for i, v in enumerate(tracked_curve(run, law["name"])) if v <= tol]
            reach = str(hits[0]) if hits else "not reached"
        v = law["verdict"]
        rows.append((law["name"], v["status"].replace("_", " "), str(v["iterations"]), reach,
                     v["reason"]))
    tol_text = f"max |e| ≤ {fmt(tol)} {unit_text}".rstrip() if tol is not None else "tolerance"
    return Table("verdicts", "How each law's run ended" + (
        "" if tol is not None else " (no stop tolerance set: every law runs all trials)"),
        ("law", "verdict", "trials", f"first trial with {tol_text}", "reason"), tuple(rows),
        align=("l", "l", "r", "r", "l"))


#: what the columns of the analysis table mean
ANALYSIS_NOTES = (
    ("verdict", "converges, monotonic (∥T∥ < 1: every trial contracts) or diverges, for "
                "the law linearised along the reference"),
    ("∥T∥", "the 2-norm of T: the largest factor by which one trial can change the "
            "stored-input correction (above 1: it can grow from one trial to the next)"),
    ("rate / trial", "the factor per trial the change settles to over the horizon (below 1: "
                     "converges)"),
    ("peak ∥T^k∥", "the largest transient amplification (2-norm of the k-th power) over "
                   "the trials, and the trial k where it occurs"),
    ("symbol rate", "the frozen-time frequency-domain factor per trial, worst over the "
                    "trial (a check of the rate, not a bound)"),
)


def analysis_table(run: RunData) -> Table | None:
    """The convergence verdict and the figures behind it, per law (analysis.json)."""
    analysis = run.analysis()
    if not analysis:
        return None
    rows = []
    for a in analysis["laws"].values():
        tr = a.get("transient") or {}
        rows.append((a["law"], a["mode"], str(a.get("verdict", "-")), fmt(a["norm_bound"]),
                     fmt(a.get("growth_rate")),
                     f"{fmt(tr.get('peak'))} ({tr.get('peak_trial', '-')})",
                     fmt(a.get("asymptotic_rate"))))
    return Table("analysis", "Convergence analysis: the whole learning law as one linear map T "
                 "of the stored input from one trial to the next, on the exact linearisation "
                 "of the plant along the reference",
                 ("law", "mode", "verdict", "∥T∥", "rate / trial", "peak ∥T^k∥ (trial)",
                  "symbol rate"), tuple(rows), align=("l", "l", "l", "r", "r", "r", "r"),
                 notes=ANALYSIS_NOTES)


def claim_table(claim: dict | None) -> Table | None:
    """The paper's claim judged, one row per claim, protocol and measure (claim.json)."""
    if not claim:
        return None
    keys = ("claim", "protocol", "measure", "pd", "self_learning", "verdict")
    return Table("claim", "The paper's claim judged by co-simulation: self-learning vs "
                 "fixed-gain PD-ILC ('holds': the self-learning law is better; errors: max |e| "
                 "over the joints)", keys,
                 tuple(tuple(str(r[k]) for k in keys) for r in claim["rows"]),
                 align=("l", "l", "l", "r", "r", "l"))
