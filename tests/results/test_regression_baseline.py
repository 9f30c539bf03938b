"""Baselines: save, check (pass, regression, improvement, missing/extra), errors, CLI, plot."""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import pytest
from results_helpers import scale_metrics

from ilc_cosim.exceptions import RegressionError
from ilc_cosim.results.regression import (
    FORMAT,
    baseline_main_check,
    baseline_main_save,
    check_baseline,
    load_baseline,
    plot_check,
    save_baseline,
)
from ilc_cosim.results.run_store import load_run

N_VALUES = 2 * 6 * 2  # laws x iterations x columns (one signal)


def test_saved_files_are_reviewable_text_and_roundtrip_exactly(tiny_result, tmp_path):
    out = save_baseline(tiny_result, tmp_path / "base", rtol=0.01, atol=1e-9)
    with (out / "curves.csv").open(newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["law", "iteration", "signal", "max_abs_error", "rms_error"]
    assert len(rows) == 1 + 2 * 6
    policy = json.loads((out / "policy.json").read_text())
    assert policy == {"format": FORMAT, "rtol": 0.01, "atol": 1e-9,
                      "columns": ["max_abs_error", "rms_error"],
                      "accept_improvements": False,  # two-sided by default
                      "run": {"name": "tiny", "source": "<python>"}}
    _, curves = load_baseline(out)
    m = tiny_result.law("fast").metrics[3]
    assert curves[("fast", "y", m.iteration)]["rms_error"] == m.rms_error["y"]  # bit for bit
    assert not list(out.glob("*.tmp"))


@pytest.mark.parametrize("source", ["result", "run", "dir"])
def test_identical_run_passes(source, tiny_result, tiny_run, tiny_run_dir, tmp_path):
    base = save_baseline(tiny_result, tmp_path / "base")
    current = {"result": tiny_result, "run": tiny_run, "dir": tiny_run_dir}[source]
    result = check_baseline(current, base)
    assert result.ok
    assert result.failures == () and result.improvements == () and result.extra == ()
    assert result.n_checked == N_VALUES
    assert "PASSED" in result.summary()


def test_five_percent_regression_beyond_one_percent_fails_naming_the_item(
    tiny_run, perturbed_run, tmp_path
):
    base = save_baseline(tiny_run, tmp_path / "base", rtol=0.01, atol=0.0)
    bad = perturbed_run(tiny_run, 1.05, law="fast", signal="y", iteration=3,
                        column="max_abs_error")
    result = check_baseline(bad, base)
    assert not result.ok
    (f,) = result.failures
    assert (f.law, f.signal, f.iteration, f.column) == ("fast", "y", 3, "max_abs_error")
    assert f.relative == pytest.approx(0.05)
    assert f.current == pytest.approx(1.05 * f.baseline)
    text = result.summary()
    assert "FAILED" in text
    assert "law 'fast', signal 'y', iteration 3, max_abs_error" in text
    assert "+5.00%" in text


def test_within_tolerance_passes_and_cli_tolerance_overrides_policy(
    tiny_run, perturbed_run, tmp_path
):
    base = save_baseline(tiny_run, tmp_path / "base", rtol=0.01, atol=0.0)
    slightly = perturbed_run(tiny_run, 1.005)
    assert check_baseline(slightly, base).ok
    worse = perturbed_run(tiny_run, 1.05)
    assert not check_baseline(worse, base).ok
    loose = check_baseline(worse, base, rtol=0.1)
    assert loose.ok and loose.policy.rtol == 0.1 and loose.policy.atol == 0.0
    # atol alone also widens the band
    assert check_baseline(worse, base, atol=10.0).ok
    with pytest.raises(RegressionError, match="rtol"):
        check_baseline(worse, base, rtol=-1.0)


def test_improvement_passes_and_is_listed_when_accepted(tiny_run, perturbed_run, tmp_path):
    base = save_baseline(tiny_run, tmp_path / "base", rtol=0.01, atol=0.0,
                         accept_improvements=True)
    assert json.loads((base / "policy.json").read_text())["accept_improvements"] is True
    better = perturbed_run(tiny_run, 0.5, law="p")
    result = check_baseline(better, base)
    assert result.ok
    assert len(result.improvements) == 6 * 2
    assert {d.law for d in result.improvements} == {"p"}
    assert all(d.relative == pytest.approx(-0.5) for d in result.improvements)
    assert "improved:" in result.summary()
    assert "regressed:" not in result.summary()
    assert "one-sided" in result.summary()


def test_two_sided_by_default_a_drop_beyond_the_band_fails(tiny_run, perturbed_run,
                                                             tmp_path):
    """A metric biased low (e.g. RMS divided by one sample too many) looks like an
    improvement: by default it fails, naming the item; the override accepts it."""
    base = save_baseline(tiny_run, tmp_path / "base", rtol=0.01, atol=0.0)
    lower = perturbed_run(tiny_run, 0.95, law="fast", signal="y", iteration=4,
                          column="rms_error")
    result = check_baseline(lower, base)
    assert not result.ok
    (f,) = result.failures
    assert (f.law, f.iteration, f.column, f.below) == ("fast", 4, "rms_error", True)
    assert result.improvements == (f,)
    text = result.summary()
    assert "FAILED" in text and "two-sided" in text and "regressed:" not in text
    assert "law 'fast', signal 'y', iteration 4, rms_error" in text
    assert "-5.00%" in text and "accept_improvements" in text
    accepted = check_baseline(lower, base, accept_improvements=True)
    assert accepted.ok and accepted.improvements == (f,)
    # inside the band either way passes: 0.995 and 1.005 of the baseline
    assert check_baseline(perturbed_run(tiny_run, 0.995), base).ok
    assert check_baseline(perturbed_run(tiny_run, 1.005), base).ok
    # just inside the band passes, both sides; just past it fails, both sides
    for factor, ok in ((0.9901, True), (1.0099, True), (0.9899, False), (1.0101, False)):
        assert check_baseline(perturbed_run(tiny_run, factor), base).ok is ok, factor


def test_accept_improvements_in_policy_json_is_validated(tiny_run, tmp_path):
    base = save_baseline(tiny_run, tmp_path / "base")
    policy = json.loads((base / "policy.json").read_text())
    (base / "policy.json").write_text(json.dumps({**policy, "accept_improvements": "yes"}))
    with pytest.raises(RegressionError, match="accept_improvements: expected true or false"):
        check_baseline(tiny_run, base)


def test_cli_helper_two_sided_exit_code(tiny_run_dir, perturbed_run_dir, tmp_path, capsys):
    base = tmp_path / "base"
    assert baseline_main_save(tiny_run_dir, base, 0.01, None) == 0
    lower = perturbed_run_dir(tiny_run_dir, 0.5, law="p")
    assert baseline_main_check(lower, base, None, None, None) == 1
    assert "lower than the baseline beyond the tolerance" in capsys.readouterr().out
    assert baseline_main_check(lower, base, None, None, None, accept_improvements=True) == 0


def test_missing_items_fail_and_extra_items_are_reported(tiny_run, tmp_path):
    from ilc_cosim.results.run_store import RunData

    base = save_baseline(tiny_run, tmp_path / "base")
    rows = [r for r in tiny_run.metrics if not (r["law"] == "p" and r["iteration"] == 4)]
    rows.append({**rows[0], "signal": "z"})
    result = check_baseline(RunData(tiny_run.path, tiny_run.info, rows, tiny_run.inputs), base)
    assert not result.ok
    assert result.failures == ()  # nothing compared regressed: missing is reported apart
    assert {(f.law, f.iteration, f.column) for f in result.missing} == {
        ("p", 4, "max_abs_error"), ("p", 4, "rms_error")}
    assert all(f.missing and math.isnan(f.current) for f in result.missing)
    assert result.extra == ((rows[0]["law"], "z", rows[0]["iteration"]),)
    assert "missing from the current run: law 'p': trial 4 (2 values)" in result.summary()


def test_nonfinite_current_fails(tiny_run, perturbed_run, tmp_path):
    base = save_baseline(tiny_run, tmp_path / "base")
    result = check_baseline(perturbed_run(tiny_run, math.nan, law="p", iteration=2), base)
    assert len(result.failures) == 2


def _bad_baseline(tiny_run, tmp_path, file, text):
    base = save_baseline(tiny_run, tmp_path / "base")
    (base / file).write_text(text)
    return base


@pytest.mark.parametrize(
    ("file", "text", "match"),
    [
        ("curves.csv", "law,iter,signal,max_abs_error,rms_error\n", "bad header"),
        ("curves.csv", "law,iteration,signal,max_abs_error,rms_error\np,1,y,abc,0.1\n",
         "non-numeric"),
        ("curves.csv", "law,iteration,signal,max_abs_error,rms_error\np,one,y,0.1,0.1\n",
         "non-numeric"),
        ("curves.csv", "law,iteration,signal,max_abs_error,rms_error\np,1,y,0.1\n",
         "expected 5 fields"),
        ("curves.csv", "law,iteration,signal,max_abs_error,rms_error\n", "no rows"),
        ("policy.json", "{not json", "malformed JSON"),
        ("policy.json", '{"format": "ilc-cosim-baseline/99", "rtol": 0.1, "atol": 0}',
         "unknown baseline format"),
        ("policy.json", f'{{"format": "{FORMAT}", "rtol": "big", "atol": 0}}', "rtol"),
        ("policy.json", f'{{"format": "{FORMAT}", "columns": ["peak"]}}', "columns"),
        ("policy.json", f'{{"format": "{FORMAT}", "rtl": 0.1}}', "unknown keys"),
    ],
)
def test_malformed_baseline_raises_naming_the_file(tiny_run, tmp_path, file, text, match):
    base = _bad_baseline(tiny_run, tmp_path, file, text)
    with pytest.raises(RegressionError, match=match) as info:
        check_baseline(tiny_run, base)
    assert str(base / file) in str(info.value)


@pytest.mark.parametrize("file", ["curves.csv", "policy.json"])
def test_missing_baseline_file_raises_naming_it(tiny_run, tmp_path, file):
    base = save_baseline(tiny_run, tmp_path / "base")
    (base / file).unlink()
    with pytest.raises(RegressionError, match="missing") as info:
        check_baseline(tiny_run, base)
    assert str(base / file) in str(info.value)


def test_missing_baseline_dir_raises_naming_it(tiny_run, tmp_path):
    with pytest.raises(RegressionError, match="no baseline directory") as info:
        check_baseline(tiny_run, tmp_path / "nowhere")
    assert str(tmp_path / "nowhere") in str(info.value)
    assert "ILC_REGEN_BASELINES" in str(info.value)


def test_cli_helpers_exit_codes_and_output(tiny_run_dir, perturbed_run_dir, tmp_path, capsys):
    base = tmp_path / "base"
    assert baseline_main_save(tiny_run_dir, base, 0.01, None) == 0
    assert json.loads((base / "policy.json").read_text())["rtol"] == 0.01
    assert "baseline written" in capsys.readouterr().out
    assert baseline_main_check(tiny_run_dir, base, None, None, None) == 0
    assert "PASSED" in capsys.readouterr().out

    bad = perturbed_run_dir(tiny_run_dir, 1.05, law="p", signal="y", iteration=5)
    png = tmp_path / "plots" / "check.png"
    assert baseline_main_check(bad, base, None, None, png) == 1
    out = capsys.readouterr().out
    assert "law 'p', signal 'y', iteration 5, max_abs_error" in out
    assert "law 'p', signal 'y', iteration 5, rms_error" in out
    assert "+5.00%" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert baseline_main_check(bad, base, 0.1, None, None) == 0
    with pytest.raises(RegressionError):
        baseline_main_check(tiny_run_dir, tmp_path / "nowhere", None, None, None)


def test_plot_check_writes_png_for_failures_and_missing(tiny_run, perturbed_run, tmp_path):
    base = save_baseline(tiny_run, tmp_path / "base", rtol=0.01, atol=0.0)
    result = check_baseline(perturbed_run(tiny_run, 2.0, law="fast", iteration=2), base)
    out = plot_check(result, tmp_path / "check.png")
    assert out.stat().st_size > 1000
    assert not list(tmp_path.glob("*.tmp"))


def test_unknown_run_type_is_a_type_error(tmp_path, tiny_run):
    base = save_baseline(tiny_run, tmp_path / "base")
    with pytest.raises(TypeError, match="expected a RunData"):
        check_baseline(42, base)  # type: ignore[arg-type]


def test_regenerating_replaces_curves(tiny_run, perturbed_run, tmp_path):
    base = save_baseline(tiny_run, tmp_path / "base")
    newer = perturbed_run(tiny_run, 3.0)
    assert not check_baseline(newer, base).ok
    save_baseline(newer, base)
    assert check_baseline(newer, base).ok
    assert Path(base / "curves.csv").read_text().count("\n") == 1 + 12


def test_cli_check_of_a_shorter_run_counts_only_comparable_values(
        tiny_run_dir, tmp_path, capsys):
    """A 3-trial run checked against a 6-trial baseline: the counts are of the values both
    hold, the real regression is listed first, the missing trials take one line."""
    from ilc_cosim.cli import main

    base = tmp_path / "base"
    assert main(["baseline", "save", str(tiny_run_dir), str(base)]) == 0
    short = tmp_path / "short"
    shutil.copytree(tiny_run_dir, short)
    rows = scale_metrics(load_run(short).metrics, 1.5, law="p", iteration=2)
    rows = [r for r in rows if r["iteration"] <= 3]
    header = ["law", "iteration", "signal", "max_abs_error", "rms_error"]
    with (short / "metrics.csv").open("w", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(header)
        writer.writerows([[r[h] if isinstance(r[h], str | int) else repr(r[h])
                           for h in header] for r in rows])
    capsys.readouterr()
    assert main(["baseline", "check", str(short), str(base)]) == 1
    lines = capsys.readouterr().out.splitlines()
    # 2 laws x 3 trials x 1 signal x 2 columns compared; 2 x 3 x 2 = 12 baseline values missing
    assert "12 values compared, 2 regressed, 0 improved; 12 baseline values missing" in lines[0]
    assert lines[1] == "regressed:"
    assert "iteration 2" in lines[2] and "+50.00%" in lines[2]
    assert lines[4] == ("missing from the current run: law 'p': trials 4-6 (6 values); "
                        "law 'fast': trials 4-6 (6 values)")
    assert len(lines) == 5  # nothing else: no line per missing value


def test_cli_save_replaces_a_baseline_only_with_overwrite(tiny_run_dir, tmp_path, capsys):
    from ilc_cosim.cli import main

    base = tmp_path / "base"
    assert main(["baseline", "save", str(tiny_run_dir), str(base)]) == 0
    before = (base / "curves.csv").stat().st_mtime_ns
    assert main(["baseline", "save", str(tiny_run_dir), str(base)]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert (base / "curves.csv").stat().st_mtime_ns == before
    assert main(["baseline", "save", str(tiny_run_dir), str(base), "--overwrite"]) == 0
