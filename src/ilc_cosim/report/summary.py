"""The summary a report opens with: what ran, how each law ended (with its first, final
and best error, in units), the verdict on the paper's claim, and every warning of the run
in plain words. Read from the run directory; nothing is recomputed."""

from __future__ import annotations

import re

from ilc_cosim.report.document import Bullets, Callout, Paragraph
from ilc_cosim.report.formatting import fmt, quantity, si_quantity
from ilc_cosim.report.style import pretty_unit, unit_of
from ilc_cosim.report.tables import tracked_curve
from ilc_cosim.results.run_data import RunData

__all__ = ["summary_blocks", "plain_warnings", "claim_sentence", "what_ran"]


def _plant_text(info: dict) -> str:
    plant = info["plant"]
    if plant.get("kind") == "fmu":
        return (f"the FMU {plant.get('model')} (FMI {plant.get('fmi_version')}, "
                f"{str(plant.get('interface', 'co_simulation')).replace('_', '-')})")
    return f"the CasADi model {plant.get('model')}"


def what_ran(run: RunData) -> str:
    """One sentence: the experiment, its laws, the plant, the trials and input limits."""
    info, cfg = run.info, run.info["config"]
    laws = run.law_names
    lim = cfg["plant"].get("input_limits")
    inputs = info["signals"]["inputs"]
    unit = pretty_unit(unit_of(info, inputs[0])) if inputs else "-"
    lim_text = (f"; actuator limits {' / '.join(fmt(float(v)) for v in lim)} {unit}"
                if lim else "; no actuator limits declared")
    desc = info.get("description", "").strip().rstrip(".")
    return (f"Experiment **{info['name']}**" + (f" ({desc})" if desc else "") + ": "
            f"{len(laws)} learning law{'s' if len(laws) != 1 else ''} "
            f"({', '.join(laws)}) on {_plant_text(info)}, up to {cfg['iterations']} trials of "
            f"{fmt(float(cfg['trial']['duration']))} s at a {fmt(float(cfg['trial']['step']))} "
            f"s step{lim_text}.")


def _tracked_unit(run: RunData) -> str | None:
    units = {unit_of(run.info, s) for s in run.info["signals"]["tracked"]}
    return units.pop() if len(units) == 1 else None


def _ending(v: dict, tol: float | None) -> str:
    status, n = v["status"], v["iterations"]
    if status == "converged":
        return f"converged: reached the tolerance in trial {n}"
    if status == "iteration_limit":
        return (f"ran all {n} trials" + (" without reaching the tolerance" if tol is not None
                                         else " (no stop tolerance set)"))
    if status == "diverged":
        return f"**diverged** in trial {n}"
    if status == "fmu_error":
        return f"**stopped by an FMU failure** in trial {n}"
    return f"{status.replace('_', ' ')} after {n} trials"


def _law_bullet(run: RunData, law: dict, analysis: dict | None) -> str:
    name = law["name"]
    curve = tracked_curve(run, name)
    unit = _tracked_unit(run)
    tol = run.info["config"]["stop"].get("tolerance")
    text = f"**{name}**: {_ending(law['verdict'], tol)}"
    if curve:
        best = min(range(len(curve)), key=lambda i: curve[i])
        ratio = curve[0] / curve[-1] if curve[-1] > 0 else float("inf")
        trend = (f"fell {fmt(ratio, 3)}-fold" if ratio > 1 else
                 f"grew {fmt(1 / ratio, 3)}-fold" if ratio > 0 else "changed")
        text += (f"; the largest joint error {trend}, from {quantity(curve[0], unit)} in "
                 f"trial 1 to {quantity(curve[-1], unit)} in trial {len(curve)} (best "
                 f"{quantity(curve[best], unit)}, trial {best + 1})")
    a = (analysis or {}).get("laws", {}).get(name)
    if a and a.get("verdict"):
        text += f"; the linear analysis says: {a['verdict']}"
    return text + "."


def claim_sentence(claim: dict) -> str:
    """The verdict on the paper's claim, counted over claim.json's comparisons."""
    parts = []
    for name in ("faster", "more accurate"):
        rows = [r for r in claim["rows"] if r["claim"] == name]
        holds = sum(r["verdict"] == "holds" for r in rows)
        fails = sum(r["verdict"] == "does not hold" for r in rows)
        parts.append(f'"{name}" holds in {holds}, fails in {fails} and is tied in '
                     f"{len(rows) - holds - fails} of {len(rows)} comparisons")
    return ("**The paper's claim** (self-learning PD-ILC is faster and more accurate than "
            "fixed-gain PD-ILC), judged by co-simulation under three protocols: "
            + "; ".join(parts) + " (section The paper's claim).")


def _laws_named(messages: list[str]) -> list[str]:
    out = []
    for m in messages:
        hit = re.search(r"law '([^']+)'", m)
        if hit and hit.group(1) not in out:
            out.append(hit.group(1))
    return out


def _quoted(laws: list[str]) -> str:
    return ", ".join(laws) if laws else "the run"


def _actuator_word(unit: str | None) -> str:
    return {"N.m": "torque", "N·m": "torque", "N": "force"}.get(unit or "", "input")


def _implausible(run: RunData, laws: list[str]) -> list[str]:
    out = []
    for law in laws:
        rows = [m for m in run.inputs if m["law"] == law]
        if not rows:
            continue
        top = max(rows, key=lambda m: m["peak_abs"])
        first = max((m for m in rows if m["iteration"] == 1), key=lambda m: m["peak_abs"],
                    default=None)
        unit = unit_of(run.info, top["input"])
        need = (f"; trial 1 needed {si_quantity(first['peak_abs'], unit)}" if first else "")
        out.append(f"Peak {_actuator_word(unit)} {si_quantity(top['peak_abs'], unit)} "
                   f"(|{top['input']}|, law {law}, trial {top['iteration']}): far above any "
                   f"real actuator of this plant{need}. The run says nothing about a real "
                   "arm unless actuator limits are declared (plant.input_limits).")
    return out


def plain_warnings(run: RunData) -> list[str]:
    """Every warning of run.json ``warnings``, in plain words, one line per kind."""
    by_kind: dict[str, list[str]] = {}
    for w in run.info.get("warnings", []):
        kind, _, message = w.partition(": ")
        by_kind.setdefault(kind, []).append(message)
    out = []
    for kind, messages in by_kind.items():
        laws = _laws_named(messages)
        if kind == "ImplausibleInputWarning":
            out += _implausible(run, laws) or messages
        elif kind == "InitialConditionWarning":
            out.append(f"The plant does not start on the desired trajectory at t = 0 "
                       f"({_quoted(laws)}): no input can remove that error, so the learned "
                       "input near t = 0 grows every trial (|u(t = 0)| in the peak-input "
                       "figure). Remedies: plant.align_start = true, a reference that starts "
                       "at the plant's state, or a forgetting factor.")
        elif kind == "InputLimitWarning":
            out.append(f"The input reached the actuator limits and was clipped "
                       f"({_quoted(laws)}): the clipped input is what the plant received and "
                       "what the law learned from.")
        elif kind == "ConvergenceWarning":
            out += [f"Convergence: {m}" for m in messages]
        else:
            out += [f"{kind.replace('Warning', '')}: {m}" for m in messages]
    return out


def summary_blocks(run: RunData, claim: dict | None) -> list:
    """The summary: what ran, one bullet per law, the claim's verdict, the warnings."""
    analysis = run.analysis()
    blocks: list = [Paragraph(what_ran(run), "lead"),
                    Bullets(tuple(_law_bullet(run, law, analysis) for law in run.info["laws"]))]
    if claim:
        blocks.append(Paragraph(claim_sentence(claim)))
    warnings = plain_warnings(run)
    if warnings:
        blocks.append(Callout(f"The run raised {len(run.info.get('warnings', []))} "
                              f"warning{'s' if len(run.info.get('warnings', [])) != 1 else ''}",
                              tuple(warnings)))
    else:
        blocks.append(Paragraph("The run raised no warnings.", "small"))
    return blocks
