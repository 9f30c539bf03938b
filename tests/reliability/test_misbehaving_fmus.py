"""Misbehaving FMUs: an FMI error, NaN outputs, a hang and a segfault end a law's run with
a reason naming the FMU, the trial and the time; in isolated mode the master survives."""

from __future__ import annotations

import multiprocessing
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from reliability_helpers import misbehave_experiment

from ilc_cosim.config import parse_experiment
from ilc_cosim.exceptions import FmuError
from ilc_cosim.master.experiment import run_experiment
from ilc_cosim.results.run_store import load_run, save_run


def _run(fmu: Path, mode: str, **kw):
    return run_experiment(parse_experiment(misbehave_experiment(fmu, mode, **kw)), quiet=True,
                          keep_trials=True)


def _leftovers() -> set[str]:
    """Temporary folders of this process (their names carry its pid: other test runs
    sharing the temp directory do not count)."""
    root = Path(tempfile.gettempdir())
    mine = (f"ilc_isolated_{os.getpid()}_", f"ilc_fmu_{os.getpid()}_")
    return {p.name for p in root.iterdir() if p.name.startswith(mine)}


@pytest.mark.parametrize("isolated", [False, True], ids=["in-process", "isolated"])
def test_fmi_error_becomes_the_verdict(misbehave_fmu, isolated) -> None:
    result = _run(misbehave_fmu, "error", fail_trial=2, isolated=isolated)
    lr = result.laws[0]
    v = lr.verdict
    assert v.status == "fmu_error" and v.iterations == 2
    assert "Misbehave.fmu" in v.reason
    assert v.reason.startswith("trial 2:")
    assert "doStep from t = 0.05" in v.reason and "error on purpose" in v.reason
    assert lr.trials[0].failure is None and lr.trials[1].failure is not None
    # the rows before the failure are kept
    assert np.isfinite(lr.trials[1].y[:51]).all() and np.isnan(lr.trials[1].y[52:]).all()


@pytest.mark.parametrize("isolated", [False, True], ids=["in-process", "isolated"])
def test_nan_output_verdict_names_trial_time_and_signal(misbehave_fmu, isolated) -> None:
    result = _run(misbehave_fmu, "nan", fail_trial=3, isolated=isolated)
    v = result.laws[0].verdict
    assert v.status == "diverged" and v.iterations == 3
    assert v.reason.startswith("trial 3: t = 0.051 s: output y is nan"), v.reason


def test_isolated_and_in_process_trials_are_identical(misbehave_fmu) -> None:
    a = _run(misbehave_fmu, "none", iterations=3)
    b = _run(misbehave_fmu, "none", iterations=3, isolated=True)
    assert b.plant_info["isolated"] is True
    for ta, tb in zip(a.laws[0].trials, b.laws[0].trials, strict=True):
        for f in ("y", "u", "e", "de", "kp", "kd"):
            np.testing.assert_array_equal(getattr(ta, f), getattr(tb, f))


def test_segfault_in_isolated_mode_is_a_verdict_and_the_run_is_saved(
    misbehave_fmu, tmp_path
) -> None:
    before = _leftovers()
    result = _run(misbehave_fmu, "segfault", fail_trial=2, isolated=True, laws=2)
    for lr in result.laws:  # the second law ran on a fresh worker
        v = lr.verdict
        assert v.status == "fmu_error" and v.iterations == 2, v
        assert "Misbehave.fmu" in v.reason and "trial 2" in v.reason
        assert "SIGSEGV" in v.reason and "t = 0.05 s reached" in v.reason, v.reason
        assert lr.trials[0].failure is None
        assert np.isfinite(lr.trials[1].y[:51]).all()
    out = save_run(result, tmp_path / "run")
    run = load_run(out)
    assert [law["verdict"]["status"] for law in run.info["laws"]] == ["fmu_error"] * 2
    assert not multiprocessing.active_children()
    assert _leftovers() <= before


def test_hang_in_isolated_mode_times_out_and_kills_the_worker(misbehave_fmu) -> None:
    before = _leftovers()
    result = _run(misbehave_fmu, "hang", fail_trial=2, isolated=True, timeout=2.0)
    v = result.laws[0].verdict
    assert v.status == "fmu_error" and v.iterations == 2
    assert "Misbehave.fmu" in v.reason and "trial 2" in v.reason
    assert "timeout of 2 s" in v.reason and "killed" in v.reason
    assert "t = 0.05 s reached" in v.reason, v.reason
    assert not multiprocessing.active_children()
    assert _leftovers() <= before


def test_per_step_protocol_reports_a_crash(misbehave_fmu) -> None:
    from ilc_cosim.master.isolated import IsolatedFmuPlant

    with IsolatedFmuPlant(misbehave_fmu, inputs=["u"], outputs=["y", "v"],
                          parameters={"mode": 4, "fail_at": 0.002}, timeout=10) as plant:
        y = np.zeros(2)
        plant.reset()
        plant.read(y)
        plant.step(np.array([1.0]), 0.001)
        plant.step(np.array([1.0]), 0.001)
        with pytest.raises(FmuError, match=r"Misbehave\.fmu.*SIGSEGV.*trial 1.*t = 0\.002"):
            plant.step(np.array([1.0]), 0.001)
        plant.reset()  # a fresh worker
        plant.read(y)
        assert y[0] == 0.0


def test_isolated_load_error_is_the_workers_message(misbehave_fmu) -> None:
    from ilc_cosim.master.isolated import IsolatedFmuPlant

    with pytest.raises(FmuError, match="no variable named 'nope'"):
        IsolatedFmuPlant(misbehave_fmu, inputs=["nope"], outputs=["y"])
    assert not multiprocessing.active_children()


def test_input_beyond_declared_limits_is_clipped_with_a_warning(
    limited_fmu, misbehave_fmu
) -> None:
    from ilc_cosim.master.trial import InputLimitWarning

    free = _run(misbehave_fmu, "none", iterations=3)
    assert np.max(np.abs(free.laws[0].trials[-1].u)) > 0.5  # the law wants more
    with pytest.warns(InputLimitWarning, match=r"law 'pd0', trial \d+: .*u in \[-0\.5, 0\.5\]"):
        limited = _run(limited_fmu, "none", iterations=3)
    for tr in limited.laws[0].trials:
        assert np.max(np.abs(tr.u)) <= 0.5
    assert any("InputLimitWarning" in w for w in limited.warnings)
