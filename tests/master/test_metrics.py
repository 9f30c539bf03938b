"""Per-trial metrics against hand-computed values: every figure on small arrays whose
norms are exact in floating point, so the checks are exact."""

from __future__ import annotations

import numpy as np
import pytest

from ilc_cosim.config import PlantConfig
from ilc_cosim.master.metrics import first_nonfinite, trial_metrics
from ilc_cosim.master.trial import TrialResult

T = np.array([0.0, 0.5, 1.0, 1.5])  # N = 3 steps, 4 samples


def _plant() -> PlantConfig:
    # two tracked signals with rates, one monitored signal
    return PlantConfig(model="robot3r", inputs=("u1", "u2"), outputs=("a", "b"),
                       velocities=("da", "db"), monitor=("m",))


def _trial(e: np.ndarray, u: np.ndarray, y_mon: np.ndarray, failure: str | None = None
           ) -> TrialResult:
    n = len(T)
    y = np.column_stack([np.zeros((n, 4)), y_mon])  # a, b, da, db, m
    zeros = np.zeros((n, 2))
    return TrialResult(iteration=3, y=y, u=u, u_ff=zeros, e=e, de=zeros, kp=zeros,
                       kd=zeros, failure=failure)


E = np.array([[3.0, 1.0], [-3.0, -2.0], [3.0, 2.0], [-3.0, 1.0]])
U = np.array([[-2.0, 4.0], [2.0, 0.0], [2.0, 0.0], [-6.0, 0.0]])
R = np.column_stack([np.zeros((4, 2)), [1.0, 1.0, 1.0, 1.0]])  # tracked refs, then m's
Y_MON = np.array([1.0, -1.0, 3.0, -1.0])  # monitored error r - y = 0, 2, -2, 2


def test_metrics_of_a_hand_made_trial_are_exact() -> None:
    m = trial_metrics(_trial(E, U, Y_MON), T, R, _plant(), 0.5)
    assert m.iteration == 3
    assert m.max_abs_error == {"a": 3.0, "b": 2.0, "m": 2.0}
    # RMS over the N + 1 = 4 samples: sqrt(sum e^2 / 4)
    assert m.rms_error == {"a": 3.0, "b": np.sqrt(10.0 / 4), "m": np.sqrt(12.0 / 4)}
    assert m.peak_input == {"u1": 6.0, "u2": 4.0}
    assert m.start_input == {"u1": 2.0, "u2": 4.0}  # |u(t = 0)|
    assert m.rms_input == {"u1": np.sqrt(48.0 / 4), "u2": 2.0}
    assert m.max_tracked_error == 3.0  # tracked only: the monitored signal is not learned
    assert m.nonfinite is None and m.failure is None


def test_rms_divides_by_the_number_of_samples() -> None:
    """The planted bug 'RMS divided by N + 1 instead of N' (one more than the number of
    samples summed): a constant error of 1 must have RMS exactly 1."""
    ones = np.ones((4, 2))
    m = trial_metrics(_trial(ones, ones, np.ones(4)), T, R, _plant(), 0.5)
    assert m.rms_error["a"] == 1.0 and m.rms_error["b"] == 1.0
    assert m.rms_input == {"u1": 1.0, "u2": 1.0}


def test_rows_after_a_failure_are_left_out() -> None:
    e = E.copy()
    e[2:] = np.nan  # the FMU failed after sample 1
    u = U.copy()
    u[2:] = np.nan
    trial = _trial(e, u, Y_MON, failure="doStep failed")
    trial.y[2:] = np.nan
    m = trial_metrics(trial, T, R, _plant(), 0.5)
    assert m.failure == "doStep failed"
    assert m.max_abs_error == {"a": 3.0, "b": 2.0, "m": 2.0}
    assert m.rms_error["a"] == 3.0 and m.rms_error["b"] == np.sqrt(5.0 / 2)
    assert m.peak_input == {"u1": 2.0, "u2": 4.0}
    assert m.nonfinite is None  # a failure is reported as such, not as a non-finite value


def test_first_nonfinite_names_the_earliest_sample() -> None:
    y = np.zeros((4, 2))
    u = np.zeros((4, 1))
    y[2, 1] = np.inf
    u[1, 0] = np.nan
    text = first_nonfinite(T, {"output": (y, ("a", "b")), "input": (u, ("u",))})
    assert text == "t = 0.5 s: input u is nan"
    assert first_nonfinite(T, {"output": (np.zeros((4, 2)), ("a", "b"))}) is None
    e = E.copy()
    e[1, 0] = np.nan
    m = trial_metrics(_trial(e, U, Y_MON), T, R, _plant(), 0.5)
    assert m.nonfinite is None  # an error is not an output or input
    u_bad = U.copy()
    u_bad[3, 1] = -np.inf
    m = trial_metrics(_trial(E, u_bad, Y_MON), T, R, _plant(), 0.5)
    assert m.nonfinite == "t = 1.5 s: input u2 is -inf"


@pytest.mark.parametrize("n_rows", [1, 4])
def test_max_tracked_error_is_over_tracked_signals_only(n_rows: int) -> None:
    e = np.zeros((4, 2))
    e[:n_rows, 1] = -0.25
    mon = np.full(4, -99.0)  # a huge monitored error does not count
    m = trial_metrics(_trial(e, U, mon), T, R, _plant(), 0.5)
    assert m.max_tracked_error == 0.25
    assert m.max_abs_error["m"] == 100.0
