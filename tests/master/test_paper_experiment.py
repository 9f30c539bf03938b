"""The paper experiment end to end: FMU and CasADi plants agree; the run directory is
complete; the CLI runs it, writes the report and exits non-zero on divergence."""

from __future__ import annotations

import csv
import dataclasses
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from ilc_cosim.cli import main
from ilc_cosim.config import builtin_toml_text, paper_literal_experiment
from ilc_cosim.exceptions import InitialConditionWarning
from ilc_cosim.master.experiment import run_experiment
from ilc_cosim.results.run_store import load_run, save_run


def short_paper(backend: str, iterations: int = 3, duration: float = 2.0, **plant):
    cfg = paper_literal_experiment()
    return dataclasses.replace(
        cfg,
        iterations=iterations,
        trial=dataclasses.replace(cfg.trial, duration=duration),
        plant=dataclasses.replace(cfg.plant, backend=backend, **plant),
    )


@pytest.fixture(scope="module")
def fmu_result():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InitialConditionWarning)
        return run_experiment(short_paper("fmu"), quiet=True, keep_trials=True)


def test_fmu_and_casadi_plants_give_the_same_metrics(fmu_result) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InitialConditionWarning)
        ref = run_experiment(short_paper("casadi"), quiet=True, keep_trials=True)
    # the FMU evaluates CasADi's generated RK4 substep, the CasADi plant the same function
    # (fmus/README.md: "FMU and Python agree bit for bit"): measured difference 0.0
    for a, b in zip(fmu_result.laws, ref.laws, strict=True):
        for ma, mb in zip(a.metrics, b.metrics, strict=True):
            assert repr(ma) == repr(mb)  # every figure, to the last bit (repr: NaN == NaN)
        for ta, tb in zip(a.trials, b.trials, strict=True):
            for field in ("y", "u", "u_ff", "e", "de", "kp", "kd"):
                np.testing.assert_array_equal(getattr(ta, field), getattr(tb, field),
                                              err_msg=field)


def test_learning_reduces_the_error_and_warns_about_the_initial_state(fmu_result) -> None:
    for lr in fmu_result.laws:
        curve = [m.max_tracked_error for m in lr.metrics]
        assert np.all(np.diff(curve) < 0), curve  # kd^2 >= 2 kp J: contracts every trial
        # the arm starts at rest while the reference starts moving: de(0) = rd(0)
        np.testing.assert_allclose(lr.trials[0].de[0], [np.pi / 6, 1.0, np.pi / 8], rtol=1e-12)
        # so the learned input at t = 0 grows by kd(0) * de(0) every trial
        kd0 = lr.trials[0].kd[0]
        u0 = np.array([tr.u[0] for tr in lr.trials])
        np.testing.assert_allclose(np.diff(u0, axis=0), np.tile(kd0 * lr.trials[0].de[0],
                                                                  (len(u0) - 1, 1)), rtol=1e-9)
    assert any("does not start on the reference" in w for w in fmu_result.warnings)


def test_align_start_removes_the_initial_error() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", InitialConditionWarning)
        result = run_experiment(short_paper("casadi", iterations=2, align_start=True), quiet=True,
                                keep_trials=True)
    for lr in result.laws:
        np.testing.assert_allclose(lr.trials[0].e[0], 0.0, atol=1e-15)
        np.testing.assert_allclose(lr.trials[0].de[0], 0.0, atol=1e-15)
    assert not result.warnings


def test_run_directory_holds_every_file(fmu_result, tmp_path: Path) -> None:
    out = save_run(fmu_result, tmp_path / "run")
    with (out / "metrics.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["law", "iteration", "signal", "max_abs_error", "rms_error"]
    assert {r["law"] for r in rows} == {"pd", "self_learning"}
    assert {r["signal"] for r in rows} == {"q1", "q2", "q3", "x", "y"}
    assert len(rows) == 2 * 3 * 5
    info = json.loads((out / "run.json").read_text())
    assert len(info["plant"]["sha256"]) == 64
    assert info["versions"]["casadi"]
    assert info["config"]["trial"] == {"duration": 2.0, "step": 0.001}
    run = load_run(out)
    assert run.kept_iterations("pd") == [1, 2, 3]
    assert run.trial("pd", 3).y.shape == (2001, 8)
    np.testing.assert_array_equal(run.trial("pd", 3).y, fmu_result.law("pd").trials[2].y)
    m = fmu_result.law("pd").metrics[-1]
    assert run.curve("pd", "q2")[-1] == m.max_abs_error["q2"]
    with pytest.raises(Exception, match="already holds a run"):
        save_run(fmu_result, out)
    leftovers = [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert leftovers == []


def test_cli_runs_an_experiment_and_writes_the_report(tmp_path: Path) -> None:
    exp = tmp_path / "short.toml"
    text = builtin_toml_text("paper-literal").replace("iterations = 30", "iterations = 2").replace(
        "duration = 10.0", "duration = 1.0")
    exp.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InitialConditionWarning)
        code = main(["run", str(exp), "--out", str(tmp_path / "run"), "--report-dir",
                     str(tmp_path / "report"), "--quiet"])
    assert code == 0
    for name in ("tracking", "gains", "tip_path", "tip_error", "error_curves", "peak_input"):
        assert (tmp_path / "report" / f"{name}.png").stat().st_size > 1000
    assert (tmp_path / "report" / "report.html").exists()
    assert (tmp_path / "report" / "report.pdf").exists()


def test_cli_diverging_law_exits_one_with_a_reason(tmp_path: Path, capsys) -> None:
    exp = tmp_path / "diverge.toml"
    # kd^2 << 2 kp J: |S| > 1 near resonance, the current-trial law diverges
    text = builtin_toml_text("paper-literal").replace("iterations = 30", "iterations = 25").replace(
        "duration = 10.0", "duration = 2.0").replace(
        "kd = [250.0, 80.0, 15.0]", "kd = [1.0, 1.0, 0.1]").replace(
        "kp = [500.0, 200.0, 50.0]", "kp = [3000.0, 3000.0, 300.0]").replace(
        "divergence_factor = 100.0", "divergence_factor = 5.0")
    exp.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        code = main(["run", str(exp), "--out", str(tmp_path / "run"), "--no-report", "--quiet"])
    assert code == 1
    err = capsys.readouterr().err
    assert "law 'pd' diverged" in err
    info = json.loads((tmp_path / "run" / "run.json").read_text())
    assert info["laws"][0]["verdict"]["status"] == "diverged"
    assert info["ok"] is False


def test_low_damping_diverges_as_the_readme_says() -> None:
    """README: with Kd = 40 on every joint and Kp = 200 (the self-learning law with the
    same gains at zero error: a_d = 30, b_d = 20), both laws of the literal paper
    experiment diverge: the error grows in every trial from the first, and the divergence
    rule (100 x the first trial's max |e|) stops pd at trial 15 and self_learning at trial
    10 (measured: max |e| 0.917 -> 97.6 rad for pd, 0.595 -> 113 for self_learning; near
    the threshold the error grows 1.6x resp. 2.2x per trial, so the stopping trial does
    not hang on rounding)."""
    from ilc_cosim.learning import FixedGains, SelfLearningGains

    cfg = paper_literal_experiment()
    low = {"pd": FixedGains(kp=200.0, kd=40.0),
           "self_learning": SelfLearningGains(a_p=200.0, b_p=200.0, c_p=10.0, a_d=30.0,
                                              b_d=20.0, c_d=1.0, d_d=10.0)}
    cfg = dataclasses.replace(cfg, laws=tuple(dataclasses.replace(law, gains=low[law.name])
                                              for law in cfg.laws))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = run_experiment(cfg, quiet=True)
    stopped = {}
    for lr in result.laws:
        curve = np.array([m.max_tracked_error for m in lr.metrics])
        assert lr.verdict.status == "diverged", lr.verdict
        assert np.all(np.diff(curve) > 0), curve  # worse in every trial
        assert curve[-1] > 100 * curve[0] >= curve[-2]  # stopped by the 100x rule
        stopped[lr.law.name] = lr.verdict.iterations
    assert stopped == {"pd": 15, "self_learning": 10}
    assert not result.ok


def test_cli_bad_config_exits_two(tmp_path: Path, capsys) -> None:
    exp = tmp_path / "bad.toml"
    exp.write_text(builtin_toml_text("paper-literal").replace(
        "iterations = 30", "iterations = 30\nspeed = 1"))
    assert main(["run", str(exp), "--quiet"]) == 2
    assert "unknown key 'speed'" in capsys.readouterr().err


def test_cli_init_writes_a_loadable_template(tmp_path: Path) -> None:
    from ilc_cosim.config import load_experiment

    path = tmp_path / "exp.toml"
    assert main(["init", str(path)]) == 0
    assert load_experiment(path).name == "exp"  # named after the file, not "paper"
    assert main(["init", str(path)]) == 2


def test_cli_analyze_writes_analysis_json_with_the_required_fields(tmp_path: Path,
                                                                   capsys) -> None:
    exp = tmp_path / "short.toml"
    exp.write_text(builtin_toml_text("paper-literal").replace("duration = 10.0", "duration = 0.5"))
    assert main(["analyze", str(exp), "--out", str(tmp_path / "run")]) == 0
    data = json.loads((tmp_path / "run" / "analysis.json").read_text())
    for law in ("pd", "self_learning"):
        entry = data["laws"][law]
        for key in ("spectral_radius", "norm_bound", "converges", "monotonic",
                    "predicted_contraction"):
            assert key in entry
        # current-trial mode: every diagonal block of the trial-to-trial operator is I
        assert entry["spectral_radius"] == pytest.approx(1.0, abs=1e-12)
        assert entry["converges"] is False and entry["verdict"] == "diverges"
    assert "self_learning" in capsys.readouterr().out
    assert main(["analyze", str(exp), "--out", str(tmp_path / "run"), "--strict",
                 "--overwrite"]) == 1  # analysis.json exists: replaced only on request
