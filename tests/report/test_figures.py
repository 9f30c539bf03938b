"""The report's figures to the standard of a control paper, checked on the matplotlib
Figure objects before they are saved: every axis labelled with a unit, one colour per law
in every figure, log scales where values span decades, the desired curve on top, the
actuator limit drawn."""

from __future__ import annotations

import re

import pytest
from matplotlib.colors import to_hex

from ilc_cosim.report.figures import FIGURE_TITLES, build_figures
from ilc_cosim.report.style import ITERATION_LABEL, LAW_COLORS

#: an axis label ends in its unit in parentheses: "q1 (rad)", "time t (s)", "ratio (-)"
UNIT = re.compile(r"\(([^()]+)\)\s*$")


@pytest.fixture(scope="module")
def figures(short_run_dir):
    from ilc_cosim.results.run_store import load_run

    return {f.key: f for f in build_figures(load_run(short_run_dir))}


def _data_axes(fig):
    return [ax for ax in fig.axes if ax.axison and ax.lines + ax.collections]


def _label(ax, which: str) -> str:
    """The axis label, or that of the panel it shares the axis with (a grid of panels
    labels its outer edge only)."""
    get = (lambda a: a.get_xlabel()) if which == "x" else (lambda a: a.get_ylabel())
    shared = ax.get_shared_x_axes() if which == "x" else ax.get_shared_y_axes()
    for a in [ax, *shared.get_siblings(ax)]:
        if get(a):
            return get(a)
    return ""


def test_every_figure_is_built(figures) -> None:
    assert sorted(figures) == sorted(FIGURE_TITLES)  # the run has an analysis.json


def test_every_axis_carries_a_label_with_a_unit(figures) -> None:
    for key, f in figures.items():
        axes = _data_axes(f.figure)
        assert axes, key
        for ax in axes:
            for which in ("x", "y"):
                label = _label(ax, which)
                if label == ITERATION_LABEL:  # a count of trials: no unit to give
                    continue
                assert UNIT.search(label), f"{key}: {which} label {label!r} has no unit"


def test_units_come_from_the_plant(figures) -> None:
    tracking = figures["tracking"].figure
    assert [ax.get_ylabel() for ax in tracking.axes if ax.get_ylabel()] == \
        ["q1 (rad)", "q2 (rad)", "q3 (rad)"]
    assert {ax.get_xlabel() for ax in tracking.axes if ax.get_xlabel()} == {"time t (s)"}
    tip = figures["tip_path"].figure
    assert tip.axes[0].get_xlabel() == "tip x (m)" and tip.axes[0].get_ylabel() == "tip y (m)"
    peak = [ax.get_ylabel() for ax in figures["peak_input"].figure.axes]
    assert peak == ["|tau1| (N·m)", "|tau2| (N·m)", "|tau3| (N·m)"]
    gains = [ax.get_ylabel() for ax in figures["gains"].figure.axes]
    assert gains[:2] == ["kp of q1 (N·m/rad)", "kd of q1 (N·m·s/rad)"]


def _law_colours(fig, laws) -> dict[str, str]:
    out = {}
    for legend in [*fig.legends, *(ax.get_legend() for ax in fig.axes if ax.get_legend())]:
        for handle, text in zip(legend.legend_handles, legend.get_texts(), strict=True):
            if text.get_text() in laws:
                out[text.get_text()] = to_hex(handle.get_color())
    return out


def test_one_law_keeps_one_colour_across_figures(figures, short_run) -> None:
    laws = short_run.law_names
    expected = {law: LAW_COLORS[i] for i, law in enumerate(laws)}
    seen = 0
    for key, f in figures.items():
        colours = _law_colours(f.figure, laws)
        for law, colour in colours.items():
            assert colour == expected[law].lower(), (key, law)
        seen += bool(colours)
    assert seen >= 6  # the legend of nearly every figure names the laws
    # in the per-law columns, every drawn curve of a law is in its colour (black: desired)
    tracking = figures["tracking"].figure
    for j, law in enumerate(laws):
        column = tracking.axes[j::len(laws)]
        colours = {to_hex(line.get_color()) for ax in column for line in ax.lines}
        assert colours == {expected[law].lower(), "#000000"}


def test_desired_curve_is_drawn_on_top(figures) -> None:
    for key in ("tracking", "tip_path"):
        for ax in _data_axes(figures[key].figure):
            desired = [ln for ln in ax.lines if to_hex(ln.get_color()) == "#000000"
                       and ln.get_linestyle() != "None"]
            others = [ln for ln in ax.lines if ln not in desired and ln.get_marker() == "None"]
            assert desired and others, key
            assert min(ln.get_zorder() for ln in desired) > max(ln.get_zorder() for ln in others)


def test_curves_that_span_decades_are_on_log_scales(figures) -> None:
    for key in ("error_curves", "tip_error", "peak_input", "error_time"):
        assert all(ax.get_yscale() == "log" for ax in _data_axes(figures[key].figure)), key


def test_peak_input_shows_the_actuator_limits(figures, short_run) -> None:
    limits = short_run.info["config"]["plant"]["input_limits"]
    axes = figures["peak_input"].figure.axes
    for ax, limit in zip(axes, limits, strict=False):
        flat = [ln for ln in ax.lines if len(set(ln.get_ydata())) == 1]
        assert any(ln.get_ydata()[0] == limit for ln in flat), limit


def test_trial_axes_have_integer_ticks(figures) -> None:
    for key in ("error_curves", "tip_error", "peak_input", "learning_rate"):
        for ax in _data_axes(figures[key].figure):
            if ax.get_xlabel() == "trial k":
                ticks = ax.get_xticks()
                assert all(float(t).is_integer() for t in ticks), (key, ticks)


def test_time_figures_show_the_first_and_last_trials(figures) -> None:
    styles = {ln.get_linestyle() for ax in figures["error_time"].figure.axes
              for ln in ax.lines}
    assert len(styles) == 3  # one line style per trial shown: 1, 5 and 10 (the last)
    titles = [ax.get_title() for ax in figures["tip_path"].figure.axes]
    assert titles == ["trial 1", "trial 10"]


def test_the_bandwidth_figure_is_left_out_without_a_study_and_a_bad_one_is_named(
        short_run_dir, tmp_path) -> None:
    import shutil

    from ilc_cosim.exceptions import ConfigError
    from ilc_cosim.results.run_store import load_run

    run_dir = tmp_path / "run"
    shutil.copytree(short_run_dir, run_dir)
    (run_dir / "bandwidth.json").unlink()
    keys = {f.key for f in build_figures(load_run(run_dir))}
    assert keys == set(FIGURE_TITLES) - {"bandwidth"}
    (run_dir / "bandwidth.json").write_text('{"law": "pd", "rows": [{"method": "dct"}]}')
    with pytest.raises(ConfigError, match=r"bandwidth\.json: malformed bandwidth study"):
        build_figures(load_run(run_dir))


def test_the_bandwidth_figure_plots_the_study_rows(figures, short_run_dir) -> None:
    import json

    study = json.loads((short_run_dir / "bandwidth.json").read_text())
    rate_ax, error_ax = figures["bandwidth"].figure.axes[:2]
    dct = sorted((r for r in study["rows"] if r["method"] == "dct"), key=lambda r: r["cutoff"])
    predicted = rate_ax.lines[0]  # the first line drawn: DCT, predicted rate - 1
    assert list(predicted.get_xdata()) == [r["cutoff"] for r in dct]
    assert list(predicted.get_ydata()) == [r["predicted_rate"] - 1.0 for r in dct]
    final = error_ax.lines[0]
    assert list(final.get_ydata()) == [r["final_error"] for r in dct]


def test_an_equation_renders_to_the_same_bytes_every_time() -> None:
    """The report of the same run is the same file: an equation's SVG carried the time
    of rendering (dc:date); two renderings are now identical."""
    import time

    from ilc_cosim.report.style import equation_bytes

    tex = r"u_{k+1}(t) = u_k(t) + k_p(e)\,e_k(t + \Delta)"
    first = equation_bytes(tex, "svg")
    time.sleep(0.01)  # the date had microseconds
    assert equation_bytes(tex, "svg") == first
    assert b"<dc:date>" not in first and first.startswith(b"<?xml")
