"""The compiled trial loop (C, calling the FMU's FMI functions) against the Python loop:
identical results bit for bit (the README's claim; measured difference exactly 0.0), on
our FMUs (FMI 2 and 3) and on a third-party FMU, including a doStep that fails
mid-trial."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from ilc_cosim.config import paper_experiment, parse_experiment
from ilc_cosim.exceptions import InitialConditionWarning
from ilc_cosim.master.experiment import run_experiment


def both_paths(cfg):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InitialConditionWarning)
        native = run_experiment(cfg, quiet=True, compiled=True, keep_trials=True)
        python = run_experiment(cfg, quiet=True, compiled=False, keep_trials=True)
    return native, python


def assert_same(native, python) -> None:
    for a, b in zip(native.laws, python.laws, strict=True):
        assert a.verdict == b.verdict
        for ta, tb in zip(a.trials, b.trials, strict=True):
            for field in ("y", "u", "u_ff", "e", "de", "kp", "kd"):
                # the same arithmetic in the same order (the law's generated C, the same
                # FMU calls): bit for bit, NaN rows after a failure included
                np.testing.assert_array_equal(getattr(ta, field), getattr(tb, field),
                                              err_msg=field)
        for ma, mb in zip(a.metrics, b.metrics, strict=True):
            assert repr(ma) == repr(mb)  # every figure, to the last bit (repr: NaN == NaN)
            assert ta.failure == tb.failure


@pytest.mark.parametrize("fmi_version", [2, 3])
@pytest.mark.parametrize("velocities", [True, False], ids=["velocity", "finite-difference"])
def test_compiled_loop_equals_python_loop(fmi_version: int, velocities: bool) -> None:
    cfg = paper_experiment()
    plant = dataclasses.replace(cfg.plant, fmi_version=fmi_version,
                                velocities=cfg.plant.velocities if velocities else ())
    cfg = dataclasses.replace(cfg, iterations=2, plant=plant,
                              trial=dataclasses.replace(cfg.trial, duration=1.0))
    native, python = both_paths(cfg)
    assert_same(native, python)


def test_compiled_loop_reports_a_failing_dostep_like_the_python_loop(thirdparty_fmus) -> None:
    cfg = parse_experiment({
        "name": "failing",
        "iterations": 2,
        "plant": {"fmu": str(thirdparty_fmus["ok"]), "inputs": ["F"], "outputs": ["pos"],
                  "velocities": ["vel"], "monitor": [],
                  "parameters": {"pos0": 0.0, "fail_at": 0.505}},
        "trial": {"duration": 1.0, "step": 0.01},
        "reference": {"signals": {"pos": "0.1*(1 - cos(pi*t))"}},
        "laws": [{"name": "pd", "type": "pd", "kp": 20.0, "kd": 10.0}],
    })
    native, python = both_paths(cfg)
    assert_same(native, python)
    verdict = native.laws[0].verdict
    assert verdict.status == "fmu_error" and verdict.iterations == 1
    assert "doStep from t = 0.5" in verdict.reason and "configured to fail" in verdict.reason
    trial = native.laws[0].trials[0]
    assert np.isfinite(trial.y[50]).all() and np.isnan(trial.y[51:]).all()


def test_without_a_compiler_the_python_loop_runs_with_a_notice(monkeypatch, capsys) -> None:
    import ilc_cosim.master.compiled as compiled
    from ilc_cosim.exceptions import BuildError, IlcWarning

    cfg = paper_experiment()
    cfg = dataclasses.replace(cfg, iterations=2,
                              trial=dataclasses.replace(cfg.trial, duration=0.5))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InitialConditionWarning)
        reference = run_experiment(cfg, quiet=True, compiled=True, keep_trials=True)

    def no_compiler(*args, **kwargs):
        raise BuildError("no C compiler found (tried $CC, cc, gcc)")

    monkeypatch.setattr(compiled, "find_compiler", no_compiler)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fallback = run_experiment(cfg, quiet=True, compiled=True, keep_trials=True)
    err = capsys.readouterr().err
    assert "notice: trial loop not compiled, using the Python loop" in err
    assert any(issubclass(w.category, IlcWarning) and "CasADi interpreter" in str(w.message)
               for w in caught)
    assert_same(reference, fallback)
