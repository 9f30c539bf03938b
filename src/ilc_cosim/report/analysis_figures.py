"""The figures of the convergence analysis and of the learning rate, drawn from
``analysis.json`` and the per-trial input changes of ``run.h5`` (nothing is computed
here: the ratio of two successive recorded changes is what the panel shows)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ilc_cosim.report.curve_figures import integer_trials
from ilc_cosim.report.figure_data import FigureData
from ilc_cosim.report.style import ITERATION_LABEL, PAGE_WIDTH, axis_label, new_figure, styled

__all__ = ["analysis_figure", "learning_rate_figure"]


def _input_unit(fd: FigureData) -> str | None:
    """The inputs' common unit (None when they differ or are unknown)."""
    units = {fd.unit(name) for name in fd.inputs}
    return units.pop() if len(units) == 1 else None


@styled
def analysis_figure(fd: FigureData, analysis: dict | None) -> Figure | None:
    """(a) The transient amplification ``||T^k||_2`` of each law's learning map over the
    trials; (b) its per-trial factor over frequency (worst over frozen times, solid) and
    the in-trial sensitivity ``sigma_max S`` (dotted)."""
    laws = [(law, (analysis or {}).get("laws", {}).get(law)) for law in fd.laws]
    laws = [(law, a) for law, a in laws if a]
    if not laws:
        return None
    fig = new_figure(PAGE_WIDTH, 2.9)
    a0, a1 = fig.subplots(1, 2)
    for law, a in laws:
        tr = a.get("transient") or {}
        amp = tr.get("amplification")
        if amp:
            k = tr.get("trials") or list(range(1, len(amp) + 1))
            a0.plot(k, [np.nan if v is None else v for v in amp], color=fd.colors[law])
        curves = a.get("curves") or {}
        if curves.get("omega") and curves.get("symbol"):
            hz = np.asarray(curves["omega"], float) / (2 * np.pi)
            a1.plot(hz[1:], np.asarray(curves["symbol"], float)[1:], color=fd.colors[law])
        if curves.get("sensitivity_omega") and curves.get("sensitivity"):
            a1.plot(np.asarray(curves["sensitivity_omega"], float) / (2 * np.pi),
                    curves["sensitivity"], color=fd.colors[law], ls=":", lw=1.0)
    for ax in (a0, a1):
        ax.axhline(1.0, color="black", lw=0.7, ls="--")
    a0.set_yscale("log")
    integer_trials(a0)
    a0.set_xlabel(ITERATION_LABEL)
    a0.set_ylabel(axis_label(r"amplification $\Vert T^k\Vert_2$", None))
    a0.set_title("(a) transient growth over the trials")
    if not a1.lines:  # an older analysis.json, or only model-based laws
        a1.text(0.5, 0.5, "no frequency curves in analysis.json\n(rerun the analysis)",
                ha="center", va="center", transform=a1.transAxes, color="0.4")
    else:
        a1.set_xscale("log")
    a1.set_xlabel(axis_label("frequency f", "Hz"))
    a1.set_ylabel(axis_label("per-trial factor / gain", None))
    a1.set_title("(b) per-trial factor by frequency")
    handles = [Line2D([], [], color=fd.colors[law], label=law) for law, _ in laws]
    handles += [Line2D([], [], color="0.3", label="learning map (worst over t)"),
                Line2D([], [], color="0.3", ls=":", lw=1.0, label="in-trial sensitivity"),
                Line2D([], [], color="black", ls="--", lw=0.7, label="1 (no growth)")]
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 6))
    return fig


def _ratios(c: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        r = c[1:] / c[:-1]
    r[~np.isfinite(r)] = np.nan
    return r


@styled
def learning_rate_figure(fd: FigureData, analysis: dict | None) -> Figure | None:
    """(a) The change of the stored input per trial, ``||u_ff,k+1 - u_ff,k||_2``, observed
    (solid) and predicted by the linearised learning map (dashed); (b) the ratio of
    successive changes (< 1: converging). None when the run holds no input changes."""
    curves = []
    for law in fd.laws:
        obs = np.asarray(fd.run.learning(law)["input_change"], float)
        if len(obs) < 3:
            continue
        obs = obs[:-1]  # the last trial makes no change
        pred = ((analysis or {}).get("laws", {}).get(law) or {}).get("predicted_input_change")
        curves.append((law, obs, None if pred is None else np.asarray(pred, float)[: len(obs)]))
    if not curves:
        return None
    fig = new_figure(PAGE_WIDTH, 2.9)
    a0, a1 = fig.subplots(1, 2)
    for law, obs, pred in curves:
        k = np.arange(1, len(obs) + 1)
        color = fd.colors[law]
        a0.plot(k, obs, color=color, lw=1.5)
        a1.plot(k[1:], _ratios(obs), color=color, lw=1.5)
        if pred is not None:
            a0.plot(k[: len(pred)], pred, color=color, lw=1.1, ls="--")
            a1.plot(k[1: len(pred)], _ratios(pred), color=color, lw=1.1, ls="--")
    a0.set_yscale("log")
    a1.axhline(1.0, color="black", lw=0.7, ls=":")
    for ax in (a0, a1):
        integer_trials(ax)
        ax.set_xlabel(ITERATION_LABEL)
    a0.set_ylabel(axis_label(r"$\Vert u_{\mathrm{ff},k+1} - u_{\mathrm{ff},k}\Vert_2$",
                             _input_unit(fd)))
    a0.set_title("(a) change of the stored input per trial")
    a1.set_ylabel(axis_label("ratio of successive changes", None))
    a1.set_title("(b) learning rate per trial (< 1: converging)")
    handles = [Line2D([], [], color=fd.colors[law], label=law) for law, _, _ in curves]
    handles += [Line2D([], [], color="0.3", lw=1.5, label="observed"),
                Line2D([], [], color="0.3", ls="--", lw=1.1, label="predicted")]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles))
    return fig
