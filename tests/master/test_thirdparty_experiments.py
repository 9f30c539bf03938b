"""Whole experiments on third-party FMUs: a negative-gain model-exchange plant learned
through scale = -1, FMI 3 arrays in an experiment file, no inherited arm defaults, the
fmu_error verdict and exit code 3, and the identification settings of [analysis]."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ilc_cosim.cli import main
from ilc_cosim.config import load_experiment, parse_experiment
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.master.experiment import run_experiment


def negative_gain(fmu: Path, scale: float, iterations: int = 15) -> dict:
    inputs = [{"name": "F", "scale": scale}] if scale != 1.0 else ["F"]
    return {
        "name": "negative_gain", "iterations": iterations,
        "plant": {"fmu": str(fmu), "inputs": inputs, "outputs": ["pos"],
                  "velocities": ["vel"], "solver": "rk4", "n_substeps": 1,
                  "parameters": {"b": -1.0, "k": 4.0, "c": 2.0, "pos_max": 100.0}},
        "trial": {"duration": 2.0, "step": 0.01},
        "reference": {"signals": {"pos": "0.1*(1 - cos(pi*t))"}},
        "laws": [{"name": "pd", "type": "pd", "kp": 20.0, "kd": 10.0}],
    }


def test_negative_gain_plant_is_learned_through_scale_minus_one(hard_stop_fmu) -> None:
    wrong = run_experiment(parse_experiment(negative_gain(hard_stop_fmu, 1.0)), quiet=True)
    assert wrong.laws[0].verdict.status == "diverged"  # positive gains on -F: unstable
    cfg = parse_experiment(negative_gain(hard_stop_fmu, -1.0))
    assert cfg.plant.scales == {"F": -1.0}
    result = run_experiment(cfg, quiet=True)
    lr = result.laws[0]
    assert lr.verdict.status == "iteration_limit"
    errs = [m.max_tracked_error for m in lr.metrics]
    # measured 3.5e-2 -> 2.9e-4 over 15 trials (ME plant, RK4): learned, not just bounded
    assert errs[-1] < errs[0] / 50, errs
    assert all(b <= a * (1 + 1e-9) for a, b in zip(errs[3:], errs[4:], strict=False)), errs
    assert result.plant_info["interface"] == "model_exchange"
    assert result.plant_info["scales"] == {"F": -1.0}


def test_fmu_plant_inherits_nothing_of_the_arm(thirdparty_fmus) -> None:
    cfg = parse_experiment({
        "name": "ms", "plant": {"fmu": str(thirdparty_fmus["ok"]), "inputs": ["F"],
                                "outputs": ["pos"]},
        "trial": {"duration": 0.1, "step": 0.01},
        "reference": {"signals": {"pos": "0.1"}},
        "laws": [{"type": "pd", "kp": 1.0, "kd": 0.0}],
    })
    assert cfg.plant.velocities == () and cfg.plant.monitor == ()
    assert cfg.plant.output_order == ("pos",)
    assert parse_experiment({"name": "arm", "reference": {"signals": {
        "q1": "0", "q2": "0", "q3": "0", "x": "0", "y": "0"}},
        "laws": [{"type": "pd", "kp": 1.0, "kd": 0.0}]}).plant.velocities == (
        "qd1", "qd2", "qd3")  # the built-in arm keeps its names
    with pytest.raises(ConfigError, match="plant.inputs: required for a third-party FMU"):
        parse_experiment({"name": "ms", "plant": {"fmu": "x.fmu", "outputs": ["pos"]},
                          "reference": {"signals": {"pos": "0"}},
                          "laws": [{"type": "pd", "kp": 1.0, "kd": 0.0}]})


def arrays_toml(path: Path, fmu: Path, extra: str = "") -> Path:
    path.write_text(f"""
name = "arrays"
iterations = 12
[plant]
fmu = "{fmu}"
inputs = ["u"]
outputs = ["y"]
[plant.parameters]
n = 2
G = [1.0, 0.5, -0.3, 2.0]
[trial]
duration = 1.0
step = 0.01
[reference.signals]
"y[1]" = "1 - cos(pi*t)"
"y[2]" = "0.5*sin(pi*t)**2"
[[laws]]
name = "p"
type = "pd"
mode = "previous"
lead = 1
kp = 0.8
kd = 0.0
{extra}
""")
    return path


def test_fmi3_array_plant_learns_and_its_analysis_predicts_it(arrays_fmus, tmp_path) -> None:
    cfg = load_experiment(arrays_toml(tmp_path / "a.toml", arrays_fmus["ok"]))
    assert cfg.plant.inputs == ("u[1]", "u[2]") and cfg.plant.outputs == ("y[1]", "y[2]")
    result = run_experiment(cfg, quiet=True)
    errs = [m.max_tracked_error for m in result.laws[0].metrics]
    from ilc_cosim.analysis import analyze_experiment

    (report,) = analyze_experiment(cfg)
    assert "identified by 'batched'" in report.linearisation
    assert report.converges
    # a coupled LTI plant, previous-mode P with lead 1: the error falls every trial
    assert errs[-1] < 1e-2 * errs[0], errs
    assert all(b < a for a, b in zip(errs, errs[1:], strict=False)), errs


def test_fmu_failure_is_fmu_error_and_exit_code_3(thirdparty_fmus, tmp_path, capsys) -> None:
    path = tmp_path / "fail.toml"
    path.write_text(f"""
name = "fails"
iterations = 3
[plant]
fmu = "{thirdparty_fmus["ok"]}"
inputs = ["F"]
outputs = ["pos"]
[plant.parameters]
fail_at = 0.05
[trial]
duration = 0.1
step = 0.01
[reference.signals]
pos = "0.1"
[[laws]]
type = "pd"
kp = 1.0
kd = 0.0
""")
    verdict = run_experiment(load_experiment(path), quiet=True).laws[0].verdict
    assert verdict.status == "fmu_error" and not verdict.ok and verdict.iterations == 1
    code = main(["run", str(path), "--out", str(tmp_path / "run"), "--no-report",
                 "--no-analysis", "--quiet"])
    err = capsys.readouterr().err
    assert code == 3
    assert "FMU failure" in err and "MassSpring.fmu" in err
    assert "status 3 (Error)" in err and "at t = 0.05" in err
    assert "configured to fail" in err  # the FMU's own log
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    assert run["laws"][0]["verdict"]["status"] == "fmu_error"


def test_analysis_settings_from_toml_and_command_line(arrays_fmus, tmp_path, capsys) -> None:
    toml = arrays_toml(tmp_path / "a.toml", arrays_fmus["state"],
                       '[analysis]\nhorizon = 40\nmethod = "state"\nseed = 3\n')
    cfg = load_experiment(toml)
    assert (cfg.analysis.horizon, cfg.analysis.method, cfg.analysis.seed) == (40, "state", 3)
    assert main(["analyze", str(toml), "--out", str(tmp_path / "an")]) == 0
    assert "analysis written to" in capsys.readouterr().out
    data = json.loads((tmp_path / "an" / "analysis.json").read_text())
    text = json.dumps(data)
    assert "'state'" in text and "40 steps" in text
    assert main(["analyze", str(toml), "--out", str(tmp_path / "an2"), "--method", "batched",
                 "--horizon", "25", "--operating-point", "0.5", "0.0"]) == 0
    text = (tmp_path / "an2" / "analysis.json").read_text()
    assert "'batched'" in text and "25 steps" in text and "error estimate" in text
    # run analyses FMUs too; --no-analysis switches it off
    assert main(["run", str(toml), "--out", str(tmp_path / "r1"), "--no-report", "--quiet",
                 "--iterations", "2"]) == 0
    assert (tmp_path / "r1" / "analysis.json").is_file()
    assert main(["run", str(toml), "--out", str(tmp_path / "r2"), "--no-report", "--quiet",
                 "--iterations", "2", "--no-analysis"]) == 0
    assert not (tmp_path / "r2" / "analysis.json").exists()
    bad = arrays_toml(tmp_path / "b.toml", arrays_fmus["ok"], "[analysis]\nhorizn = 40\n")
    with pytest.raises(ConfigError, match="analysis: unknown key 'horizn'") as info:
        load_experiment(bad)
    assert str(bad) in str(info.value)
    assert main(["analyze", str(bad)]) == 2


def test_identification_is_fast_and_states_its_error(arrays_fmus, hard_stop_fmu) -> None:
    from ilc_cosim.analysis.fmu_linearise import identify_lifted_plant
    from ilc_cosim.plants import FmuPlant

    kw = dict(inputs=["u"], outputs=["y"], parameters={"n": 2, "G": [1, 0.5, -0.3, 2]})
    n = 60
    with FmuPlant(arrays_fmus["ok"], **kw) as fp:
        g_b, info_b = identify_lifted_plant(fp, np.zeros((n, 2)), 0.01, method="batched")
        g_p, info_p = identify_lifted_plant(fp, np.zeros((n, 2)), 0.01, method="pulse",
                                            check=False)
    assert info_b["steps"] == (2 * 2 + 2) * n  # 2 pulse pairs + the random check
    assert info_p["steps"] == 2 * 2 * n * n
    # LTI: the batched and the one-trial-per-pulse G agree; central differences of a
    # linear plant, rounding only: measured 0 (identical arithmetic per column), so exact
    np.testing.assert_array_equal(g_b, g_p)
    assert info_b["relative_error"] < 2e-15  # measured 2e-16 (10x)
    # the bouncing mass is not LTI about rest: batched misses much, auto falls back
    with FmuPlant(hard_stop_fmu, inputs=["F"], outputs=["pos", "vel"], solver="rk4",
                  n_substeps=1, parameters={"pos0": 0.9}) as fp:
        u = np.full((60, 1), 2.0)
        _, batched = identify_lifted_plant(fp, u, 0.01, method="batched")
        _, auto = identify_lifted_plant(fp, u, 0.01, method="auto")
    assert batched["relative_error"] > 0.1  # measured 2.0: the impact moves with the pulse
    assert auto["method"] == "state" and auto["batched_error"] == batched["relative_error"]
    # LTV-exact sweeps; what remains is the central-difference error at the impact:
    # measured 2.2e-8
    assert auto["relative_error"] < 2e-7


def test_input_without_effect_warns(arrays_fmus) -> None:
    from ilc_cosim.analysis.fmu_linearise import identify_lifted_plant
    from ilc_cosim.exceptions import IdentificationWarning
    from ilc_cosim.plants import FmuPlant

    with FmuPlant(arrays_fmus["ok"], inputs=["u"], outputs=["y"],
                  parameters={"n": 2, "G": [1.0, 0.0, 0.0, 0.0]}) as fp:
        with pytest.warns(IdentificationWarning, match=r"near\) zero for input\(s\) u\[2\]"):
            _, info = identify_lifted_plant(fp, np.zeros((20, 2)), 0.01)
    assert info["no_effect"] == ["u[2]"]
