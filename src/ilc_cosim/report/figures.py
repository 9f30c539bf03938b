"""The figures of a run report, in report order, each with a caption that says what to see.

``build_figures(run)`` returns :class:`ReportFigure` objects holding the
:class:`~matplotlib.figure.Figure` (not yet saved, so tests can inspect the axes);
``paper_figures(run, out_dir)`` writes them as PNG files. Drawn from the run directory
only (nothing is recomputed).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from matplotlib.figure import Figure

from ilc_cosim.report.analysis_figures import analysis_figure, learning_rate_figure
from ilc_cosim.report.curve_figures import (
    error_curves_figure,
    peak_input_figure,
    tip_error_figure,
)
from ilc_cosim.report.figure_data import FigureData
from ilc_cosim.report.run_figures import (
    error_time_figure,
    gains_figure,
    tip_path_figure,
    tracking_figure,
)
from ilc_cosim.report.style import save_figure
from ilc_cosim.results.run_data import RunData

__all__ = ["FIGURE_TITLES", "ReportFigure", "build_figures", "paper_figures"]

#: short titles of the figures, by key (the file is ``<key>.png``)
FIGURE_TITLES = {
    "error_curves": "Tracking error over the trials",
    "tracking": "Joint trajectories (paper fig. 8)",
    "error_time": "Tracking error over time",
    "tip_path": "Tip path (paper fig. 10)",
    "tip_error": "Tip error over the trials (paper fig. 11)",
    "gains": "Learning gains over time (paper fig. 9)",
    "peak_input": "Peak input over the trials",
    "learning_rate": "Learning rate, predicted and observed",
    "analysis": "Convergence analysis",
    "bandwidth": "The Q-filter trade-off",
}


@dataclass(frozen=True)
class ReportFigure:
    """One figure of the report: ``key`` (file name), short ``title``, ``caption`` (what
    to see) and the matplotlib ``figure``."""

    key: str
    title: str
    caption: str
    figure: Figure


def _trials_text(fd: FigureData) -> str:
    shown = sorted({k for law in fd.laws for k in fd.shown(law)})
    return ", ".join(map(str, shown[:-1])) + f" and {shown[-1]}" if len(shown) > 1 else \
        ", ".join(map(str, shown))


def _captions(fd: FigureData) -> dict[str, str]:
    its = _trials_text(fd)
    limit = fd.input_limits()
    return {
        "error_curves": (
            "Largest (solid, with markers) and RMS (dashed) tracking error of every signal "
            "per trial, log scale; colour: law. A straight falling line is a constant "
            "contraction per trial; a curve that levels off has reached what the law can "
            "learn; a rising one diverges. Joints in rad (first row), tip in m."),
        "tracking": (
            f"Each joint (rows) of each law (columns) at trials {its} against the desired "
            "trajectory (black, drawn on top). Line style: trial, from dotted (first) to "
            "solid (last); where the last trial is hidden under the black line, it tracks."),
        "error_time": (
            f"Magnitude of the tracking error |e(t)| of each joint at trials {its}, log "
            "scale. The gap between the curves is what learning removed; error left near "
            "t = 0 or at the end of the trial is where the law cannot act."),
        "tip_path": (
            "Tip path in the plane in the first trial (left) and the last (right), every law "
            "in its colour against the desired path (black, dashed, on top); circle: start, "
            "square: end of the desired path."),
        "tip_error": (
            "Largest tip error in X and Y per trial, log scale (paper fig. 11); the paper "
            "expects the self-learning law below the fixed-gain law."),
        "gains": (
            "Proportional and derivative learning gains over time in the first (dashed) and "
            "the last (solid) trial. A fixed-gain law is a flat line; the self-learning "
            "gains rise with the error, so they fall as the error is learned away."),
        "peak_input": (
            "Largest |u| of each input per trial (solid) and |u(t = 0)| (dashed), log scale"
            + (", with the actuator limit (red, dotted): above it the input is clipped"
               if limit is not None else "; no actuator limit is declared for this plant")
            + ". A peak that grows trial after trial asks for torques no real actuator of "
            "the arm delivers (flagged, when the run warned of it)."),
        "learning_rate": (
            "(a) How much the stored input changes from one trial to the next, observed in "
            "the co-simulation (solid) and predicted by the linearised learning map from the "
            "first observed change (dashed); (b) the ratio of successive changes: below 1 "
            "the law converges, and the closer predicted and observed, the better the "
            "linear analysis describes the run."),
        "bandwidth": (
            "The Q-filter trade-off of one law (ilc-cosim bandwidth): (a) the learning rate "
            "per trial minus 1 that the lifted map predicts (lines) and the co-simulation "
            "shows (markers), above 0 diverging; (b) the error left after the last trial "
            "and at the best trial. Low cut-offs leave a floor of unlearned error, high ones "
            "let growth through; scipy's filtfilt adds growth of its own at the trial's "
            "edges, the DCT filter (a contraction) does not."),
        "analysis": (
            "(a) Transient amplification ||T^k||_2 of each law's learning map over k trials "
            "(a lower bound): above 1 an error can grow before it decays; (b) the per-trial "
            "factor over frequency (worst over the trial, solid) and the in-trial "
            "sensitivity (dotted): frequencies above 1 are amplified from trial to trial "
            "unless the Q-filter removes them."),
    }


def build_figures(run: RunData) -> list[ReportFigure]:
    """Every figure of ``run``'s report, in report order (figures with nothing to draw,
    e.g. a tip path without monitored signals, are left out)."""
    fd = FigureData(run)
    analysis = run.analysis()
    builders = {
        "error_curves": lambda: error_curves_figure(fd),
        "tracking": lambda: tracking_figure(fd),
        "error_time": lambda: error_time_figure(fd),
        "tip_path": lambda: tip_path_figure(fd),
        "tip_error": lambda: tip_error_figure(fd),
        "gains": lambda: gains_figure(fd),
        "peak_input": lambda: peak_input_figure(fd),
        "learning_rate": lambda: learning_rate_figure(fd, analysis),
        "analysis": lambda: analysis_figure(fd, analysis),
        "bandwidth": lambda: _bandwidth(run),
    }
    captions = _captions(fd)
    out = []
    for key, build in builders.items():
        fig = build()
        if fig is not None:
            out.append(ReportFigure(key, FIGURE_TITLES[key], captions[key], fig))
    return out


def _bandwidth(run: RunData) -> Figure | None:
    """The bandwidth study's figure when the run directory holds ``bandwidth.json``."""
    import json

    from ilc_cosim.exceptions import ConfigError
    from ilc_cosim.report.bandwidth_figure import bandwidth_fig

    path = run.path / "bandwidth.json"
    if not path.is_file():
        return None
    try:
        study = json.loads(path.read_text(encoding="utf-8"))
        return bandwidth_fig(study)
    except (ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f"{path}: malformed bandwidth study: {exc}") from None


def paper_figures(run: RunData, out_dir: str | Path) -> dict[str, Path]:
    """Write the figures of ``run`` into ``out_dir`` as PNG; return ``{key: path}``."""
    out = Path(out_dir)
    return {f.key: save_figure(f.figure, out / f"{f.key}.png") for f in build_figures(run)}
