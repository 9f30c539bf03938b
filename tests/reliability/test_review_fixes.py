"""Regressions found in review: --overwrite never deletes a non-run directory; hostile
expressions and non-finite trial settings are ConfigErrors; non-finite references are
refused; align_start aligns the rates too; FMU states can be freed."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest

from ilc_cosim.cli import main
from ilc_cosim.config import TrialConfig, paper_experiment, paper_toml_text
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.master.experiment import run_experiment
from ilc_cosim.reference import Reference
from ilc_cosim.results.run_store import save_run


@pytest.fixture(scope="module")
def tiny_result():
    cfg = paper_experiment()
    cfg = dataclasses.replace(cfg, iterations=1, plant=dataclasses.replace(
        cfg.plant, backend="casadi"), trial=dataclasses.replace(cfg.trial, duration=0.01))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run_experiment(cfg, quiet=True, keep_trials=True)


def test_overwrite_refuses_a_directory_that_is_not_a_run(tiny_result, tmp_path: Path) -> None:
    precious = tmp_path / "thesis"
    (precious / "sub").mkdir(parents=True)
    (precious / "thesis.tex").write_text("years of work")
    with pytest.raises(ConfigError, match="not an ilc-cosim run directory"):
        save_run(tiny_result, precious, overwrite=True)
    assert (precious / "thesis.tex").read_text() == "years of work"
    assert (precious / "sub").is_dir()
    # a previous run is replaced
    run = save_run(tiny_result, tmp_path / "run")
    save_run(tiny_result, run, overwrite=True)
    (tmp_path / "file").write_text("x")
    with pytest.raises(ConfigError, match="not a directory"):
        save_run(tiny_result, tmp_path / "file", overwrite=True)


def test_cli_overwrite_of_a_foreign_directory_exits_two(tmp_path: Path, capsys) -> None:
    foreign = tmp_path / "notes"
    foreign.mkdir()
    (foreign / "a.txt").write_text("keep")
    exp = tmp_path / "e.toml"
    exp.write_text(paper_toml_text().replace("duration = 10.0", "duration = 0.01"))
    assert main(["run", str(exp), "--out", str(foreign), "--overwrite", "--quiet",
                 "--no-report", "--no-analysis"]) == 2
    assert "refusing to replace" in capsys.readouterr().err
    assert (foreign / "a.txt").read_text() == "keep"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("1" + "0" * 400 + "*t", "too large"),
        ("sin(t, t)", r"sin\(\) takes 1 argument"),
        ("min(t)", r"min\(\) takes 2 arguments"),
        ("-" * 5000 + "t", "expected at most"),
        ("(" * 990 + "t" + ")" * 990, "nested too deeply|cannot parse"),
        ("sin(" * 390 + "t" + ")" * 390, "nested too deeply|cannot parse"),
    ],
)
def test_hostile_expressions_are_config_errors(text: str, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        Reference(expressions={"q": text})


@pytest.mark.parametrize("bad", [float("inf"), float("nan"), -1.0])
def test_non_finite_trial_settings_are_config_errors(bad: float) -> None:
    with pytest.raises(ConfigError, match="trial.duration"):
        TrialConfig(duration=bad, step=0.001)


def test_non_finite_reference_is_refused_naming_signal_and_time() -> None:
    ref = Reference(expressions={"q": "log(t)"})
    with pytest.raises(ConfigError, match=r"q: the value is -inf at t = 0 s"):
        ref.evaluate(np.linspace(0, 1, 11))


def test_align_start_aligns_rates_without_velocity_outputs() -> None:
    cfg = paper_experiment()
    cfg = dataclasses.replace(
        cfg, iterations=1, trial=dataclasses.replace(cfg.trial, duration=0.1),
        plant=dataclasses.replace(cfg.plant, backend="casadi", velocities=(),
                                  monitor=("qd1", "qd2", "qd3"), align_start=True),
        reference=Reference(expressions={
            **dict(paper_experiment().reference.expressions),
            "qd1": "pi/6*cos(pi*t/6)", "qd2": "cos(t)", "qd3": "pi/8 + 0*t"},
            constants=paper_experiment().reference.constants),
    )
    result = run_experiment(cfg, quiet=True, keep_trials=True)
    y0 = result.laws[0].trials[0].y[0]
    names = result.output_names
    np.testing.assert_allclose([y0[names.index(n)] for n in ("qd1", "qd2", "qd3")],
                               [np.pi / 6, 1.0, np.pi / 8], rtol=1e-15)


def test_fmu_states_can_be_freed(tmp_path: Path) -> None:
    from ilc_cosim.exceptions import FmuError
    from ilc_cosim.export import ensure_fmu
    from ilc_cosim.plants import FmuPlant

    path = ensure_fmu("robot3r")
    with FmuPlant(path, inputs=["tau1", "tau2", "tau3"], outputs=["q1"]) as plant:
        states = [plant.get_state() for _ in range(3)]
        plant.free_state(states[1])
        plant.free_state(states[1])  # idempotent
        plant.set_state(states[0])
        with pytest.raises(FmuError, match="live state"):
            plant.set_state(states[1])
        plant.set_inputs(np.array([1.0, 2.0, 3.0]))
        np.testing.assert_array_equal(plant.get_real(["tau1", "tau3"]), [1.0, 3.0])
