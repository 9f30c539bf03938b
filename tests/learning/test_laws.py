"""Learning laws: the paper's gain functions, modes, options and parameter validation."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ilc_cosim.exceptions import ConfigError
from ilc_cosim.learning import FixedGains, LearningLaw, QFilter, SelfLearningGains

SL = SelfLearningGains(a_p=2.0, b_p=3.0, c_p=4.0, a_d=0.5, b_d=1.5, c_d=2.0, d_d=3.0)


def eval_gains(gains, e):
    sym = ca.SX.sym("e", len(e))
    kp, kd = gains.expressions(sym)
    f = ca.Function("g", [sym], [kp, kd])
    kp_v, kd_v = f(np.asarray(e, float))
    return np.asarray(kp_v).ravel(), np.asarray(kd_v).ravel()


def test_self_learning_gains_match_equations_3_and_4() -> None:
    e = np.array([-0.7, 0.0, 0.3])
    kp, kd = eval_gains(SL, e)
    np.testing.assert_allclose(kp, 2.0 + 3.0 * (1 - 1 / np.cosh(4.0 * e)), rtol=1e-15)
    np.testing.assert_allclose(kd, 0.5 + 1.5 / (1 + 2.0 * np.exp(3.0 * e)), rtol=1e-15)
    # the paper's stated extremes: kp(0) = a_p, kd(0) = a_d + b_d/(1 + c_d)
    assert kp[1] == pytest.approx(2.0)
    assert kd[1] == pytest.approx(0.5 + 1.5 / 3.0)


def test_gain_bounds_cover_every_value_the_law_takes() -> None:
    (kp_lo, kp_hi), (kd_lo, kd_hi) = SL.bounds(1)
    e = np.linspace(-5, 5, 201)
    kp, kd = eval_gains(SL, e)
    assert np.all(kp >= float(kp_lo) - 1e-12) and np.all(kp <= float(kp_hi) + 1e-12)
    assert np.all(kd >= float(kd_lo) - 1e-12) and np.all(kd <= float(kd_hi) + 1e-12)


def test_self_learning_gain_bounds_are_attained_not_just_valid() -> None:
    """The planted bug 'kp upper bound a_p + 2 b_p': every value inside a bound that is
    too wide still passes the test above, so check that each bound is the value the gain
    takes at zero or very large error (sech(4 * 20) and exp(-3 * 20) vanish in floating
    point, so these values are exact)."""
    (kp_lo, kp_hi), (kd_lo, kd_hi) = (tuple(np.asarray(b, float).ravel() for b in pair)
                                      for pair in SL.bounds(2))
    kp, kd = eval_gains(SL, [0.0, 20.0])
    np.testing.assert_array_equal(kp_lo, [2.0, 2.0])
    np.testing.assert_array_equal(kp_hi, [5.0, 5.0])  # a_p + b_p
    assert kp[0] == kp_lo[0] and kp[1] == kp_hi[0]  # inf at e = 0, sup as |e| -> inf
    kd_far = eval_gains(SL, [20.0, -20.0])[1]
    np.testing.assert_array_equal(kd_lo, [0.5, 0.5])  # a_d, as e -> +inf
    np.testing.assert_array_equal(kd_hi, [2.0, 2.0])  # a_d + b_d, as e -> -inf
    np.testing.assert_array_equal(kd_far, [0.5, 2.0])
    per_signal = SelfLearningGains(a_p=[1.0, 2.0], b_p=[3.0, 4.0], c_p=1.0, a_d=[0.1, 0.2],
                                   b_d=[0.3, 0.4], c_d=1.0, d_d=1.0)
    (lo, hi), (dlo, dhi) = (tuple(np.asarray(b, float).ravel() for b in pair)
                            for pair in per_signal.bounds(2))
    np.testing.assert_array_equal(np.concatenate([lo, hi, dlo, dhi]),
                                  [1.0, 2.0, 4.0, 6.0, 0.1, 0.2, 0.4, 0.2 + 0.4])
    (flo, fhi), (fdlo, fdhi) = FixedGains(kp=[1.0, 2.0], kd=3.0).bounds(2)
    for got, want in ((flo, [1.0, 2.0]), (fhi, [1.0, 2.0]), (fdlo, [3.0, 3.0]),
                      (fdhi, [3.0, 3.0])):
        np.testing.assert_array_equal(np.asarray(got, float).ravel(), want)


def test_gains_and_laws_are_frozen() -> None:
    import dataclasses

    law = LearningLaw("l", FixedGains(kp=1.0, kd=1.0))
    for obj, field in ((SL, "a_p"), (FixedGains(1.0, 1.0), "kp"), (law, "mode"),
                       (QFilter(1.0), "cutoff")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(obj, field, 0.0)


def test_incremental_gain_is_kp_plus_kp_prime_times_e() -> None:
    law = LearningLaw("sl", SL)
    jac = law.increment_jacobians(1)
    for e, de in [(0.2, 0.1), (-0.5, 2.0), (0.0, -1.0)]:
        d_e, d_de = (float(v) for v in jac(e, de))
        kp = 2.0 + 3.0 * (1 - 1 / math.cosh(4.0 * e))
        dkp = 3.0 * 4.0 * math.tanh(4.0 * e) / math.cosh(4.0 * e)
        z = 2.0 * math.exp(3.0 * e)
        dkd = -1.5 * 3.0 * z / (1 + z) ** 2
        assert d_e == pytest.approx(kp + dkp * e + dkd * de, rel=1e-12)
        assert d_de == pytest.approx(0.5 + 1.5 / (1 + z), rel=1e-12)


def test_modes_place_the_pd_term_in_the_trial_or_between_trials() -> None:
    gains = FixedGains(kp=2.0, kd=0.5)
    u_ff, e, de = np.array([1.0]), np.array([0.3]), np.array([-0.2])
    for mode, inside in (("current", True), ("previous", False), ("both", True)):
        u, kp, kd = LearningLaw("l", gains, mode=mode).step_function(1)(u_ff, e, de)
        expected = 1.0 + (2.0 * 0.3 + 0.5 * -0.2 if inside else 0.0)
        assert float(u) == pytest.approx(expected, rel=1e-15)
        assert float(kp) == 2.0 and float(kd) == 0.5
    u_applied = np.array([[1.0], [2.0], [3.0]])
    errs = np.array([[0.1], [0.2], [0.3]])
    rates = np.zeros((3, 1))
    cur = LearningLaw("l", gains, mode="current").update(u_applied, errs, rates, 0.01)
    np.testing.assert_array_equal(cur, u_applied)
    prev = LearningLaw("l", gains, mode="previous").update(u_applied, errs, rates, 0.01)
    np.testing.assert_allclose(prev, u_applied + 2.0 * errs)
    lead = LearningLaw("l", gains, mode="previous", lead=1).update(u_applied, errs, rates, 0.01)
    np.testing.assert_allclose(lead[:, 0], [1.4, 2.6, 3.6])


def test_forgetting_and_input_limit() -> None:
    law = LearningLaw("l", FixedGains(kp=1.0, kd=0.0), mode="current", forgetting=0.1,
                      input_limit=(2.5,))
    u_applied = np.array([[1.0], [3.0], [-4.0]])
    out = law.update(u_applied, np.zeros((3, 1)), np.zeros((3, 1)), 0.01)
    np.testing.assert_allclose(out[:, 0], [0.9, 2.5, -2.5])
    u, _, _ = law.step_function(1)(np.array([2.0]), np.array([1.0]), np.array([0.0]))
    assert float(u) == 2.5


def test_q_filter_is_zero_phase_and_low_pass() -> None:
    dt = 0.001
    t = np.arange(0, 2, dt)
    slow = np.sin(2 * np.pi * 1.0 * t)
    fast = 0.5 * np.sin(2 * np.pi * 200.0 * t)
    out = QFilter(cutoff=20.0, order=2).apply(np.column_stack([slow + fast]), dt)[:, 0]
    inner = slice(200, -200)
    # the 1 Hz part passes with no lag (|H|^2 at 1/20 of the cut-off is 1 - 1e-10)
    np.testing.assert_allclose(out[inner], slow[inner], atol=2e-3)
    with pytest.raises(ConfigError, match="Nyquist"):
        QFilter(cutoff=600.0).apply(np.zeros((10, 1)), dt)


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf"), "2", True])
def test_invalid_gain_is_a_config_error_naming_the_parameter(bad) -> None:
    with pytest.raises(ConfigError, match="kd"):
        FixedGains(kp=1.0, kd=bad)
    with pytest.raises(ConfigError, match="b_p"):
        SelfLearningGains(a_p=1, b_p=bad, c_p=1, a_d=1, b_d=1, c_d=1, d_d=1)


def test_law_validation() -> None:
    g = FixedGains(kp=1.0, kd=1.0)
    with pytest.raises(ConfigError, match="mode"):
        LearningLaw("l", g, mode="future")
    with pytest.raises(ConfigError, match="forgetting"):
        LearningLaw("l", g, forgetting=1.0)
    with pytest.raises(ConfigError, match="c_d"):
        SelfLearningGains(a_p=1, b_p=1, c_p=1, a_d=1, b_d=1, c_d=0.0, d_d=1)
    with pytest.raises(ConfigError, match="1 or 3 values"):
        LearningLaw("l", FixedGains(kp=[1.0, 2.0], kd=1.0)).step_function(3)


finite = st.floats(min_value=0.0, max_value=1e6, allow_nan=False)


@given(st.lists(finite, min_size=1, max_size=5), st.one_of(
    st.floats(max_value=-1e-9), st.just(float("nan")), st.just(float("-inf"))))
def test_any_list_with_a_bad_entry_is_rejected(values: list[float], bad: float) -> None:
    FixedGains(kp=values, kd=values)  # valid lists are accepted
    with pytest.raises(ConfigError, match="kp"):
        FixedGains(kp=[*values, bad], kd=1.0)


# -- the law's parts, one by one (each test kills a class of mutants of law.py) ----------


def test_mode_properties_truth_table() -> None:
    g, fb = FixedGains(1.0, 1.0), FixedGains(2.0, 1.0)
    table = {  # mode: (acts_in_trial, learns_between_trials, stores_applied_input)
        "current": (True, False, True), "previous": (False, True, True),
        "both": (True, True, True), "parallel": (True, True, False)}
    for mode, expected in table.items():
        law = LearningLaw("l", g, mode=mode, feedback=fb if mode == "parallel" else None)
        assert (law.acts_in_trial, law.learns_between_trials,
                law.stores_applied_input) == expected, mode


def test_step_function_clips_to_the_law_limit_and_the_plant_limits() -> None:
    g = FixedGains(kp=1.0, kd=0.0)
    step = LearningLaw("l", g, input_limit=(2.0, 3.0, 4.0)).step_function(3)
    u, _, _ = step(np.zeros(3), np.array([5.0, -5.0, 1.0]), np.zeros(3))
    np.testing.assert_array_equal(np.asarray(u).ravel(), [2.0, -3.0, 1.0])
    scalar = LearningLaw("l", g, input_limit=[2.5]).step_function(3)
    u, _, _ = scalar(np.zeros(3), np.array([5.0, -5.0, 1.0]), np.zeros(3))
    np.testing.assert_array_equal(np.asarray(u).ravel(), [2.5, -2.5, 1.0])
    # plant limits (lo, hi) per input, infinite ones ignored, on top of the law's limit
    lo, hi = np.array([-1.0, -np.inf, 0.5]), np.array([np.inf, 2.0, 0.75])
    step = LearningLaw("l", g).step_function(3, (lo, hi))
    for e, want in (([-7.0, 9.0, 0.0], [-1.0, 2.0, 0.5]), ([7.0, -9.0, 1.0], [7.0, -9.0, 0.75]),
                    ([1e299, -1e299, 0.6], [1e299, -1e299, 0.6])):
        u, _, _ = step(np.zeros(3), np.array(e), np.zeros(3))
        np.testing.assert_array_equal(np.asarray(u).ravel(), want)
    both = LearningLaw("l", g, input_limit=(0.9,)).step_function(3, (lo, hi))
    u, _, _ = both(np.zeros(3), np.array([-7.0, 9.0, 0.0]), np.zeros(3))
    np.testing.assert_array_equal(np.asarray(u).ravel(), [-0.9, 0.9, 0.5])


def test_update_clips_and_shifts_past_the_trial_end() -> None:
    law = LearningLaw("l", FixedGains(kp=1.0, kd=0.0), mode="previous", lead=5,
                      input_limit=[10.0, 0.5])
    u = np.zeros((3, 2))
    e = np.array([[1.0, -1.0], [2.0, -2.0], [3.0, -3.0]])
    out = law.update(u, e, np.zeros((3, 2)), 0.01)
    # a lead beyond the trial repeats the last sample everywhere; then the limits
    np.testing.assert_array_equal(out, [[3.0, -0.5]] * 3)
    assert law.input_limit == (10.0, 0.5) and isinstance(law.input_limit, tuple)


def test_parallel_mode_learns_on_the_stored_input_and_needs_it() -> None:
    law = LearningLaw("l", FixedGains(2.0, 0.0), mode="parallel", lead=0,
                      feedback=FixedGains(7.0, 0.0))
    u_applied, u_ff = np.full((3, 1), 5.0), np.full((3, 1), 1.0)
    e = np.array([[0.5], [1.0], [1.5]])
    out = law.update(u_applied, e, np.zeros((3, 1)), 0.01, u_ff=u_ff)
    np.testing.assert_array_equal(out[:, 0], [2.0, 3.0, 4.0])  # u_ff + 2 e, not u_applied
    with pytest.raises(ConfigError, match="pass u_ff"):
        law.update(u_applied, e, np.zeros((3, 1)), 0.01)
    # in the trial: the fixed feedback (7 e), not the learning gains
    u, kp, kd = law.step_function(1)(np.array([1.0]), np.array([0.5]), np.array([0.0]))
    assert float(u) == 1.0 + 3.5 and float(kp) == 2.0


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"name": "not an identifier"}, "law name"),
    ({"name": 3}, "law name"),
    ({"gains": (1.0, 1.0)}, "gains must be FixedGains"),
    ({"lead": True}, "lead expected an integer"),
    ({"lead": 1.0}, "lead expected an integer"),
    ({"lead": -1}, "lead expected an integer"),
    ({"lead": 100_001}, "lead expected an integer"),
    ({"forgetting": True}, "forgetting"),
    ({"forgetting": -0.1}, "forgetting"),
    ({"forgetting": float("nan")}, "forgetting"),
    ({"forgetting": "0.1"}, "forgetting"),
    ({"input_limit": (0.0,)}, "input_limit"),
    ({"mode": "parallel"}, "needs fixed feedback"),
    ({"mode": "parallel", "feedback": SL}, "needs fixed feedback"),
    ({"feedback": FixedGains(1.0, 1.0)}, "only used by mode 'parallel'"),
])
def test_law_validation_names_the_problem(kwargs, match) -> None:
    args = {"name": "l", "gains": FixedGains(1.0, 1.0), **kwargs}
    with pytest.raises(ConfigError, match=match):
        LearningLaw(**args)


def test_law_boundaries_are_accepted() -> None:
    g = FixedGains(1.0, 1.0)
    assert LearningLaw("l", g, lead=100_000).lead == 100_000
    assert LearningLaw("l", g, lead=0, forgetting=0).forgetting == 0
    assert LearningLaw("l", g, forgetting=0.999).forgetting == 0.999
    assert LearningLaw("l", SL).type_name == "self_learning"
    assert LearningLaw("l", g).type_name == "pd"
    law = LearningLaw("l", g)
    assert (law.mode, law.lead, law.forgetting, law.q_filter, law.input_limit) == (
        "current", 0, 0.0, None, None)


def test_sizes_are_checked_for_every_per_signal_parameter() -> None:
    g3 = FixedGains(kp=[1.0, 2.0, 3.0], kd=1.0)
    LearningLaw("l", g3).check_size(3)
    LearningLaw("l", FixedGains(1.0, 1.0)).check_size(3)  # one value serves every signal
    for law, param, n in (
            (LearningLaw("l", g3), "kp", 2),
            (LearningLaw("l", FixedGains(1.0, 1.0), input_limit=(1.0, 2.0)), "input_limit", 3),
            (LearningLaw("l", FixedGains(1.0, 1.0), mode="parallel",
                         feedback=FixedGains(kp=[1.0, 2.0], kd=1.0)), "feedback.kp", 3)):
        with pytest.raises(ConfigError, match=rf"{param} needs 1 or {n} values"):
            law.check_size(n)
        for build in (law.step_function, law.increment_jacobians,
                      lambda k, law=law: law.increment_function(k, 4)):
            with pytest.raises(ConfigError, match=f"needs 1 or {n} values"):
                build(n)


def test_per_signal_fixed_gains_evaluate_per_signal() -> None:
    kp, kd = eval_gains(FixedGains(kp=[1.0, 2.0, 3.0], kd=[4.0, 5.0, 6.0]), [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(kp, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(kd, [4.0, 5.0, 6.0])
    sl = SelfLearningGains(a_p=[1.0, 2.0], b_p=0.0, c_p=1.0, a_d=[3.0, 4.0], b_d=0.0,
                           c_d=1.0, d_d=1.0)
    kp, kd = eval_gains(sl, [0.5, -0.5])
    np.testing.assert_array_equal(kp, [1.0, 2.0])
    np.testing.assert_array_equal(kd, [3.0, 4.0])
    with pytest.raises(ConfigError, match="expected 1 or 3 gain values, got 2"):
        FixedGains(kp=[1.0, 2.0], kd=1.0).expressions(ca.SX.sym("e", 3))


def test_gain_tuple_checks() -> None:
    from ilc_cosim.learning.gains import as_gain_tuple

    assert as_gain_tuple("kp", [1, 2], n=2) == (1.0, 2.0)
    assert as_gain_tuple("kp", [1], n=3) == (1.0,)
    assert as_gain_tuple("kp", 0) == (0.0,)
    with pytest.raises(ConfigError, match=r"kp: expected 1 or 3 values, got 2"):
        as_gain_tuple("kp", [1, 2], n=3)
    with pytest.raises(ConfigError, match=r"kp: expected numbers, got True"):
        as_gain_tuple("kp", [1.0, True])
    with pytest.raises(ConfigError, match=r"kp: expected values >= 0, got -1.0"):
        as_gain_tuple("kp", [-1.0])
    with pytest.raises(ConfigError, match=r"c: expected values > 0, got 0.0"):
        as_gain_tuple("c", [0.0], positive=True)
    with pytest.raises(ConfigError, match="at least one value"):
        as_gain_tuple("kp", [])
    with pytest.raises(ConfigError, match="a number or a list"):
        as_gain_tuple("kp", "1.0")


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"cutoff": 0.0}, "cutoff"), ({"cutoff": True}, "cutoff"), ({"cutoff": float("inf")},
                                                               "cutoff"),
    ({"cutoff": 1.0, "order": 0}, "order"), ({"cutoff": 1.0, "order": 9}, "order"),
    ({"cutoff": 1.0, "order": True}, "order"), ({"cutoff": 1.0, "order": 2.0}, "order"),
    ({"cutoff": 1.0, "method": "fir"}, "method"),
])
def test_q_filter_validation(kwargs, match) -> None:
    with pytest.raises(ConfigError, match=match):
        QFilter(**kwargs)


def test_q_filter_defaults_boundaries_and_nyquist() -> None:
    q = QFilter(5.0)
    assert (q.order, q.method) == (2, "dct")
    assert QFilter(1.0, 1).order == 1 and QFilter(1.0, 8).order == 8
    with pytest.raises(ConfigError, match="Nyquist"):
        QFilter(cutoff=500.0).coefficients(1e-3)  # exactly the Nyquist frequency
    b, a = QFilter(cutoff=499.0).coefficients(1e-3)
    assert len(b) == len(a) == 3


def test_filtfilt_on_a_trial_shorter_than_its_padding() -> None:
    """padlen = min(3 max(len a, len b), n - 1): a 5-sample trial with an order-2 filter
    pads 4 samples (scipy's own default, 9, would be refused)."""
    from scipy.signal import filtfilt

    x = np.arange(5.0)[:, None] ** 2
    q = QFilter(50.0, 2, "filtfilt")
    b, a = q.coefficients(1e-3)
    np.testing.assert_array_equal(q.apply(x, 1e-3), filtfilt(b, a, x, axis=0, padlen=4))
    long = np.sin(np.arange(40.0))[:, None]
    np.testing.assert_array_equal(q.apply(long, 1e-3), filtfilt(b, a, long, axis=0, padlen=9))


def test_model_based_law_validation() -> None:
    from ilc_cosim.learning import ModelBasedUpdate

    zero, mb = FixedGains(0.0, 0.0), ModelBasedUpdate("norm_optimal")
    fb = FixedGains(1.0, 1.0)
    ok = LearningLaw("m", zero, mode="previous", model_based=mb)
    assert ok.type_name == "norm_optimal" and ok.learns_between_trials
    par = LearningLaw("m", zero, mode="parallel", feedback=fb, model_based=mb)
    assert par.model_based is mb
    for kwargs, match in (
            ({"mode": "current"}, "mode expected 'previous' or 'parallel'"),
            ({"mode": "both"}, "mode expected 'previous' or 'parallel'"),
            ({"gains": FixedGains(0.0, 1.0)}, "no PD learning gains"),
            ({"gains": FixedGains(1.0, 0.0)}, "no PD learning gains"),
            ({"gains": SelfLearningGains(0, 0, 0, 0, 0, 1, 0)}, "no PD learning gains"),
            ({"lead": 1}, "lead and forgetting are not used"),
            ({"forgetting": 0.1}, "lead and forgetting are not used"),
            ({"model_based": "gradient"}, "must be a ModelBasedUpdate")):
        args = {"name": "m", "gains": zero, "mode": "previous", "model_based": mb, **kwargs}
        with pytest.raises(ConfigError, match=match):
            LearningLaw(**args)
    with pytest.raises(ConfigError, match="weights needs 1 or 2 values"):
        LearningLaw("m", zero, mode="previous",
                    model_based=ModelBasedUpdate("norm_optimal", weights=(1.0, 2.0, 3.0))
                    ).check_size(2)
