"""The committed paper baseline (tests/data/baselines/paper_literal) checked from the other
side: its metrics recomputed from a fresh run's saved signals (``run.h5`` through
``load_run(dir).trial(law, k)``) by a second, plain formula, so that a bias in the
metrics code (which wrote the baseline too) cannot hide behind the baseline check; and
the inputs table's ``start_abs`` column the README quotes."""

from __future__ import annotations

import csv
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from ilc_cosim.config import paper_literal_experiment
from ilc_cosim.exceptions import IlcWarning
from ilc_cosim.results.regression import check_baseline, load_baseline
from ilc_cosim.results.run_store import load_run, record_run

BASELINE = Path(__file__).parents[1] / "data" / "baselines" / "paper_literal"


@pytest.fixture(scope="module")
def paper_dir(tmp_path_factory) -> Path:
    """The literal paper experiment (2 laws x 30 trials, the FMU), every trial stored."""
    out = tmp_path_factory.mktemp("paper_baseline") / "run"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IlcWarning)  # initial condition, implausible input
        record_run(paper_literal_experiment(), out, quiet=True)
    return out


def _recomputed(run_dir: Path) -> dict[tuple[str, str, int], tuple[float, float]]:
    """``(law, signal, k) -> (max |r - y|, RMS)`` from the stored signals, by hand:
    RMS = sqrt(fsum(e_i^2) / n) over the n = N + 1 samples (math.fsum: exactly rounded,
    a different summation from numpy's pairwise one)."""
    run = load_run(run_dir)
    names = run.info["signals"]
    out = {}
    for law in run.law_names:
        assert run.kept_iterations(law) == list(range(1, 31))
        for k in range(1, 31):
            y = run.trial(law, k).y
            for j, sig in enumerate(names["reference_names"]):
                e = run.r[:, j] - y[:, names["output_names"].index(sig)]
                rms = math.sqrt(math.fsum(float(v) * float(v) for v in e) / len(e))
                out[(law, sig, k)] = (float(np.max(np.abs(e))), rms)
    return out


def test_metrics_recomputed_from_the_saved_signals(paper_dir: Path) -> None:
    """metrics.csv (the master's figures) equals the plain recomputation: max |e| exactly
    (the same subtraction), RMS to rounding (numpy's pairwise sum against an exactly
    rounded one over 10,001 samples: measured 1.0e-14 relative; 1e-13 is 10x). An RMS
    over N + 2 or N samples is off by 5e-5 relative and fails."""
    by_hand = _recomputed(paper_dir)
    with (paper_dir / "metrics.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(by_hand) == 2 * 30 * 5
    worst = 0.0
    for row in rows:
        mx, rms = by_hand[(row["law"], row["signal"], int(row["iteration"]))]
        assert float(row["max_abs_error"]) == mx, row
        worst = max(worst, abs(float(row["rms_error"]) / rms - 1))
    assert worst < 1e-13, worst


def test_committed_baseline_agrees_with_the_recomputation(paper_dir: Path) -> None:
    """The committed curves against the plain recomputation of a fresh run, within the
    baseline's own two-sided band (rtol 1e-6 + atol 1e-12): a baseline written by biased
    metrics code fails here even when the code and the baseline agree with each other."""
    policy, curves = load_baseline(BASELINE)
    assert not policy.accept_improvements  # the paper baseline is checked two-sided
    by_hand = _recomputed(paper_dir)
    assert set(curves) == set(by_hand)
    worst = 0.0
    for key, values in curves.items():
        for column, mine in zip(("max_abs_error", "rms_error"), by_hand[key], strict=True):
            base = values[column]
            assert abs(base - mine) <= policy.atol + policy.rtol * abs(base), (key, column)
            worst = max(worst, abs(base / mine - 1))
    # measured 1.0e-14 (the RMS summation order; max |e| agrees exactly); another
    # compiler's FMU adds last-bit rounding grown over 30 trials; the band is 1e-6
    print(f"committed baseline vs recomputation: worst relative difference {worst:.2e}")
    assert worst < 1e-6
    result = check_baseline(load_run(paper_dir), BASELINE)  # and the check itself
    assert result.ok and not result.improvements, result.summary()


def test_start_input_column_grows_by_kd_times_the_initial_rate(paper_dir: Path) -> None:
    """README: the arm starts at rest while the reference moves (dq_d(0) = [pi/6, 1, pi/8]
    rad/s), so the stored input at t = 0 grows by kd(0) de(0) = [131, 80, 5.9] N m per
    trial: the ``start_abs`` column of inputs.csv."""
    with (paper_dir / "inputs.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["law", "iteration", "input", "peak_abs", "start_abs", "rms"]
    kd0 = np.array([250.0, 80.0, 15.0])  # pd's Kd; self_learning: a_d + b_d / (1 + c_d)
    step = kd0 * np.array([np.pi / 6, 1.0, np.pi / 8])
    np.testing.assert_allclose(step, [130.9, 80.0, 5.89], rtol=5e-4)  # the README's figures
    for law in ("pd", "self_learning"):
        start = np.array([[float(r["start_abs"]) for r in rows
                           if r["law"] == law and r["input"] == name]
                          for name in ("tau1", "tau2", "tau3")]).T  # (30, 3)
        assert start.shape == (30, 3)
        # u_k(0) = k kd(0) de(0): e(0) = 0 exactly (q(0) = q_d(0) = 0), de(0) = rd(0);
        # k additions of the same increment: rounding ~k ulp, measured 1.6e-15 relative
        np.testing.assert_allclose(np.diff(start, axis=0), np.tile(step, (29, 1)),
                                   rtol=1.6e-14, atol=0)
        np.testing.assert_allclose(start[0], step, rtol=1e-15, atol=0)
