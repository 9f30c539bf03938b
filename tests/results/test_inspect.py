"""``ilc-cosim show``, ``compare`` and ``plot`` (in-process): exit codes, what they print,
the files they write, figures with labelled axes."""

from __future__ import annotations

import csv
import warnings
from pathlib import Path

import matplotlib
import pytest

from ilc_cosim.cli import main
from ilc_cosim.config import builtin_toml_text
from ilc_cosim.exceptions import InitialConditionWarning
from ilc_cosim.results.inspect import compare_runs, summarize_run

matplotlib.use("Agg")

SMALL = (builtin_toml_text("paper-literal")
         .replace('backend = "fmu"', 'backend = "casadi"')
         .replace("duration = 10.0", "duration = 0.5"))


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("inspect")
    out = []
    for name, iterations in (("a", 2), ("b", 4)):
        toml = root / f"{name}.toml"
        toml.write_text(SMALL.replace("iterations = 30", f"iterations = {iterations}"))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", InitialConditionWarning)
            assert main(["run", str(toml), "--out", str(root / name), "--no-report",
                         "--no-analysis", "--quiet"]) == 0
        out.append(root / name)
    return out[0], out[1]


def test_show_prints_what_ran_verdicts_errors_and_warnings(runs, capsys) -> None:
    capsys.readouterr()
    assert main(["show", str(runs[0])]) == 0
    text = capsys.readouterr().out
    assert "status: complete" in text
    assert "pd (pd, current): iteration_limit after 2 trials (2 with full signals)" in text
    summary = summarize_run(runs[0])
    final = summary.laws[0].final["q1"]
    assert f"q1 {final:.3e} rad" in text
    assert "warnings: 2" in text and "InitialConditionWarning" in text


def test_show_of_a_missing_run_exits_two(tmp_path, capsys) -> None:
    assert main(["show", str(tmp_path / "none")]) == 2
    assert "not a run directory" in capsys.readouterr().err


def test_compare_judges_each_signal_and_writes_figure_and_table(runs, tmp_path, capsys) -> None:
    capsys.readouterr()
    assert main(["compare", str(runs[0]), str(runs[1]), "--out", str(tmp_path / "cmp")]) == 0
    text = capsys.readouterr().out
    c = compare_runs(*runs)
    assert len(c.rows) == 2 * 5  # laws x (tracked + monitored signals)
    # four trials of learning beat two on every joint of both laws (errors contract)
    assert all(r.better == "B" for r in c.rows if r.signal.startswith("q")), c.rows
    assert f"B better on {c.count('B')}" in text
    with (tmp_path / "cmp" / "comparison.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["law_a"], r["signal"], r["better"]) for r in rows] == [
        (r.law_a, r.signal, r.better) for r in c.rows]
    assert float(rows[0]["a_final_max_abs_error"]) == c.rows[0].a  # written exactly
    assert (tmp_path / "cmp" / "comparison.png").stat().st_size > 1000


def test_compare_of_a_run_with_itself_is_equal_everywhere(runs) -> None:
    c = compare_runs(runs[0], runs[0])
    assert {r.better for r in c.rows} == {"equal"}


def test_comparison_figure_axes_are_labelled_with_units(runs, tmp_path) -> None:
    import matplotlib.pyplot as plt

    from ilc_cosim.report import inspect_figures

    seen = []
    real = inspect_figures.save_figure

    def keep(fig, path):
        seen.append([(ax.get_xlabel(), ax.get_ylabel()) for ax in fig.axes])
        return real(fig, path)

    inspect_figures.save_figure = keep
    try:
        inspect_figures.comparison_figure(compare_runs(*runs), *runs, tmp_path / "c.png")
        inspect_figures.signal_figure(runs[1], 3, "q2", tmp_path / "s.png")
        inspect_figures.signal_figure(runs[1], 3, "tau1", tmp_path / "u.png")
    finally:
        inspect_figures.save_figure = real
        plt.close("all")
    # one unit style in every figure: "quantity (unit)", time in s, N.m printed N·m
    assert seen[0][0] == ("trial k", "max |e| of q1 (rad)")
    assert seen[0][3] == ("trial k", "max |e| of x (m)")
    assert seen[1] == [("time t (s)", "q2 (rad)")]
    assert seen[2] == [("time t (s)", "tau1 (N·m)")]


def test_plot_writes_the_figure_and_refuses_a_trial_not_stored(runs, tmp_path, capsys) -> None:
    out = tmp_path / "q1.png"
    assert main(["plot", str(runs[1]), "--iteration", "4", "--signal", "q1",
                 "--out", str(out)]) == 0
    assert out.stat().st_size > 1000
    assert main(["plot", str(runs[1]), "--iteration", "9", "--signal", "q1",
                 "--out", str(tmp_path / "x.png")]) == 2
    assert "signals of trial 9 are not stored" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()
    assert main(["plot", str(runs[1]), "--iteration", "1", "--signal", "nope",
                 "--out", str(tmp_path / "y.png")]) == 2
    assert "no signal 'nope'" in capsys.readouterr().err


def test_show_says_when_a_run_is_being_written(runs, capsys) -> None:
    from ilc_cosim.results.run_store import RunStore

    with RunStore(runs[0], resume=True):  # holds the run's lock, as a live writer does
        assert summarize_run(runs[0]).being_written
        assert main(["show", str(runs[0])]) == 0
        assert "(being written now)" in capsys.readouterr().out
    assert not summarize_run(runs[0]).being_written
