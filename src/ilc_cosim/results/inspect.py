"""Looking at runs: what a run directory holds (``show``) and how two runs compare.

These functions read run directories and compute the summaries; the CLI only prints
them (``ilc-cosim show RUN``, ``ilc-cosim compare A B``) and the figures are drawn by
:mod:`ilc_cosim.report.inspect_figures`.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from ilc_cosim.results.run_data import RunData, load_run
from ilc_cosim.results.run_store import is_being_written

__all__ = ["LawSummary", "RunSummary", "SignalComparison", "RunComparison", "summarize_run",
           "compare_runs", "format_summary", "format_comparison", "as_run"]

#: Relative difference of final errors below which two runs count as equal: a tenth of
#: the smallest difference the reports show (they print three significant digits).
EQUAL_RTOL = 1e-3


def as_run(run: RunData | str | os.PathLike) -> RunData:
    """``run`` itself, or the run directory at that path read with :func:`load_run`."""
    return run if isinstance(run, RunData) else load_run(run)


@dataclass(frozen=True)
class LawSummary:
    """One law of a run: how it ended and its first and final errors.

    Attributes
    ----------
    name, kind, mode : str
    status : str
        ``converged``, ``iteration_limit``, ``diverged``, or ``running`` (not ended).
    reason : str
    trials : int
        Complete trials.
    kept : int
        Trials whose full signals are stored.
    first, final : dict[str, float]
        Max |e| per tracked and monitored signal in the first and the last trial
        (signal units, see ``RunSummary.units``).
    """

    name: str
    kind: str
    mode: str
    status: str
    reason: str
    trials: int
    kept: int
    first: dict[str, float]
    final: dict[str, float]


@dataclass(frozen=True)
class RunSummary:
    """What ran, how it ended, and its warnings (``ilc-cosim show``)."""

    path: Path
    name: str
    description: str
    status: str
    being_written: bool
    created: str
    resumed: tuple[str, ...]
    plant: dict
    duration: float
    step: float
    iterations: int
    store: str
    laws: tuple[LawSummary, ...]
    signals: tuple[str, ...]
    units: dict[str, str]
    warnings: tuple[str, ...]


def summarize_run(run: RunData | str | os.PathLike) -> RunSummary:
    """The :class:`RunSummary` of a run directory (complete, running or killed)."""
    run = as_run(run)
    info = run.info
    names = info["signals"]
    signals = tuple(names["tracked"]) + tuple(names["monitor"])
    laws = []
    for law in info["laws"]:
        v = law.get("verdict") or {}
        first = {s: float(run.curve(law["name"], s)[0]) for s in signals
                 if len(run.curve(law["name"], s))}
        final = {s: float(run.curve(law["name"], s)[-1]) for s in signals
                 if len(run.curve(law["name"], s))}
        laws.append(LawSummary(
            name=law["name"], kind=law["type"], mode=law["mode"],
            status=v.get("status", "running"), reason=v.get("reason", "not ended"),
            trials=len(run.curve(law["name"], signals[0])) if signals else 0,
            kept=len(run.kept_iterations(law["name"])), first=first, final=final))
    cfg = info["config"]
    return RunSummary(
        path=run.path, name=info["name"], description=info.get("description", ""),
        status=run.status, being_written=is_being_written(run.path),
        created=info.get("created", ""), resumed=tuple(info.get("resumed", [])),
        plant=dict(info.get("plant", {})), duration=cfg["trial"]["duration"],
        step=cfg["trial"]["step"], iterations=cfg["iterations"],
        store=info.get("store", {}).get("policy", "all"), laws=tuple(laws),
        signals=signals, units=dict(info.get("plant", {}).get("units", {})),
        warnings=tuple(info.get("warnings", [])))


def _unit(units: dict[str, str], name: str) -> str:
    return f" {units[name]}" if units.get(name) else ""


def format_summary(s: RunSummary) -> str:
    """The text ``ilc-cosim show`` prints."""
    plant = s.plant
    what = plant.get("model") or plant.get("kind", "?")
    if plant.get("kind") == "system":
        what += f" (system {Path(str(plant.get('ssp'))).name}, {plant.get('master')}, " \
                f"sha256 {str(plant.get('sha256'))[:12]})"
    if plant.get("fmu"):
        what += f" (FMU {Path(plant['fmu']).name}, sha256 {str(plant.get('sha256'))[:12]})"
    state = s.status + (" (being written now)" if s.being_written else
                        " (its writer stopped: resume with ilc-cosim run --resume)"
                        if s.status != "complete" else "")
    lines = [f"run {s.name}: {s.description}" if s.description else f"run {s.name}",
             f"  directory: {s.path}", f"  status: {state}",
             f"  created: {s.created}" + (f"; resumed {len(s.resumed)}x" if s.resumed else ""),
             f"  plant: {what}",
             f"  trial: {s.duration:g} s at {s.step:g} s; up to {s.iterations} iterations; "
             f"signals stored: {s.store}", "", "laws:"]
    for law in s.laws:
        lines.append(f"  {law.name} ({law.kind}, {law.mode}): {law.status} after "
                     f"{law.trials} trials ({law.kept} with full signals)")
        lines.append(f"    {law.reason}")
        if law.final:
            errs = ", ".join(f"{k} {v:.3e}{_unit(s.units, k)}" for k, v in law.final.items())
            lines.append(f"    final max|e|: {errs}")
    lines += ["", f"warnings: {len(s.warnings)}"]
    lines += [f"  {w}" for w in s.warnings]
    return "\n".join(lines)


@dataclass(frozen=True)
class SignalComparison:
    """The final max |e| of one law and signal in runs A and B, and which is better.

    ``better`` is ``"A"``, ``"B"`` or ``"equal"`` (relative difference below ``rtol``).
    """

    law_a: str
    law_b: str
    signal: str
    unit: str
    a: float
    b: float
    better: str

    @property
    def ratio(self) -> float:
        """``b / a`` (below 1: B has the smaller error)."""
        return self.b / self.a if self.a else math.inf


@dataclass(frozen=True)
class RunComparison:
    """Two runs side by side (``ilc-cosim compare A B``)."""

    a: RunSummary
    b: RunSummary
    rows: tuple[SignalComparison, ...]
    pairs: tuple[tuple[str, str], ...]
    rtol: float

    def count(self, who: str) -> int:
        """Rows where ``who`` (``"A"``, ``"B"``, ``"equal"``) is the verdict."""
        return sum(r.better == who for r in self.rows)


def _judge(a: float, b: float, rtol: float) -> str:
    if not (math.isfinite(a) and math.isfinite(b)):
        return "A" if math.isfinite(a) else "B" if math.isfinite(b) else "equal"
    if abs(a - b) <= rtol * max(abs(a), abs(b)):
        return "equal"
    return "A" if a < b else "B"


def compare_runs(a: RunData | str | os.PathLike, b: RunData | str | os.PathLike, *,
                 rtol: float = EQUAL_RTOL) -> RunComparison:
    """Compare the final max |e| of every signal, law by law (laws of the same name; if
    the runs share no law name, the laws in run order).

    Parameters
    ----------
    rtol : float
        Final errors whose relative difference is at most ``rtol`` are ``"equal"``.
    """
    sa, sb = summarize_run(a), summarize_run(b)
    names_b = [law.name for law in sb.laws]
    pairs = [(law.name, law.name) for law in sa.laws if law.name in names_b]
    if not pairs:
        pairs = [(x.name, y.name) for x, y in zip(sa.laws, sb.laws, strict=False)]
    la, lb = {x.name: x for x in sa.laws}, {x.name: x for x in sb.laws}
    rows = []
    for na, nb in pairs:
        for sig in sa.signals:
            if sig in la[na].final and sig in lb[nb].final:
                va, vb = la[na].final[sig], lb[nb].final[sig]
                rows.append(SignalComparison(na, nb, sig, sa.units.get(sig, ""), va, vb,
                                             _judge(va, vb, rtol)))
    return RunComparison(sa, sb, tuple(rows), tuple(pairs), rtol)


def format_comparison(c: RunComparison) -> str:
    """The table ``ilc-cosim compare`` prints."""
    lines = [f"A: {c.a.path} ({c.a.name}, {c.a.status})",
             f"B: {c.b.path} ({c.b.name}, {c.b.status})", ""]
    for side, s in (("A", c.a), ("B", c.b)):
        for law in s.laws:
            lines.append(f"  {side} {law.name}: {law.status} after {law.trials} trials")
    lines += ["", f"{'law':<28} {'signal':<8} {'A final max|e|':>15} {'B final max|e|':>15} "
                  f"{'B/A':>8}  better"]
    for r in c.rows:
        law = r.law_a if r.law_a == r.law_b else f"{r.law_a} vs {r.law_b}"
        unit = f" {r.unit}" if r.unit else ""
        lines.append(f"{law:<28} {r.signal + unit:<8} {r.a:>15.4e} {r.b:>15.4e} "
                     f"{r.ratio:>8.3f}  {r.better}")
    lines += ["", f"A better on {c.count('A')}, B better on {c.count('B')}, equal (within "
                  f"{c.rtol:g} relative) on {c.count('equal')} of {len(c.rows)} signals"]
    return "\n".join(lines)
