"""The whole-law learning map against the master itself, the Q-filter operator against
scipy, and hand-derived operators for forgetting and lead.

The reference for ``T`` is independent of the analysis code: the master's own trial runner
and between-trial update (``TrialRunner.run`` + ``next_input``) on a linear plant, whose
stored-input map ``f -> f_next`` is affine, so its columns ``f_next(f + e_i) - f_next(f)``
are ``T`` exactly (up to rounding).
"""

from __future__ import annotations

import numpy as np
import pytest
from analysis_helpers import LinearPlant, double_integrator, lti_trajectory

from ilc_cosim.analysis.conditions import LinearisedExperiment, learning_map_for
from ilc_cosim.analysis.learning_map import LearningMap
from ilc_cosim.analysis.qfilter_operator import QFilterOperator
from ilc_cosim.learning import FixedGains, LearningLaw, QFilter
from ilc_cosim.master.trial import TrialRunner

DT = 0.01


def _master_map(law: LearningLaw, a, b, c, n_steps: int) -> np.ndarray:
    """``T`` by the master: columns of ``f_next(e_i) - f_next(0)`` on a linear plant."""
    plant = LinearPlant(a, b, c)
    t = np.arange(n_steps + 1) * DT
    r = np.sin(3 * t)[:, None]
    rd = 3 * np.cos(3 * t)[:, None]
    runner = TrialRunner(plant, law, r, rd, DT, has_velocity=True, compiled=False)

    def f_next(f: np.ndarray) -> np.ndarray:
        return runner.next_input(runner.run(f, 1))[:, 0]

    base = f_next(np.zeros((n_steps + 1, 1)))
    cols = []
    for i in range(n_steps + 1):
        f = np.zeros((n_steps + 1, 1))
        f[i, 0] = 1.0
        cols.append(f_next(f) - base)
    return np.column_stack(cols)


def _analysis_map(law: LearningLaw, a, b, c, n_steps: int) -> LearningMap:
    lin = lti_trajectory(a, b, c, n_steps, DT)
    le = LinearisedExperiment(lin, None, 1, True, np.arange(n_steps + 1) * DT, "test")
    return learning_map_for(le, law)


LAWS = [
    LearningLaw("cur", FixedGains(20.0, 6.0), mode="current"),
    LearningLaw("prev", FixedGains(20.0, 6.0), mode="previous", lead=1),
    LearningLaw("both", FixedGains(20.0, 6.0), mode="both", lead=1, forgetting=0.05),
    LearningLaw("par", FixedGains(8.0, 3.0), mode="parallel", lead=3,
                feedback=FixedGains(20.0, 6.0)),
    LearningLaw("cur_q", FixedGains(20.0, 6.0), mode="current", q_filter=QFilter(8.0, 2)),
    LearningLaw("par_qff", FixedGains(8.0, 3.0), mode="parallel", lead=2, forgetting=0.02,
                feedback=FixedGains(20.0, 6.0), q_filter=QFilter(5.0, 3, "filtfilt")),
    LearningLaw("prev_lead0", FixedGains(20.0, 6.0), mode="previous", lead=0),
]


@pytest.mark.parametrize("law", LAWS, ids=[law.name for law in LAWS])
def test_learning_map_equals_the_masters_update(law: LearningLaw) -> None:
    a, b, c = double_integrator(2.0, DT)
    n = 40
    expected = _master_map(law, a, b, c, n)
    got = _analysis_map(law, a, b, c, n).dense()
    # both are exact linear maps of the same arithmetic; measured max difference 1.3e-13
    # relative to max|T| over the laws (rounding of two evaluation orders); 1.3e-12 is 10x
    np.testing.assert_allclose(got, expected, rtol=0, atol=1.3e-12 * np.abs(expected).max())


@pytest.mark.parametrize("law", LAWS, ids=[law.name for law in LAWS])
def test_adjoint_is_the_transpose(law: LearningLaw) -> None:
    a, b, c = double_integrator(2.0, DT)
    tmap = _analysis_map(law, a, b, c, 30)
    dense = tmap.dense()
    size = tmap.n_samples * tmap.nu
    eye = np.eye(size).reshape(tmap.n_samples, tmap.nu, size)
    adj = tmap.apply_adjoint(eye).reshape(size, size)
    # transposition is exact algebra; rounding, measured 8.6e-15 relative to max|T|
    np.testing.assert_allclose(adj, dense.T, rtol=0, atol=9e-14 * np.abs(dense).max())


def test_forgetting_and_lead_by_hand_on_a_delay_plant() -> None:
    """y_{k+1} = g u_k, P-type previous-trial law with lead 1 and forgetting phi:
    f_{j+1,k} = (1 - phi) f_{j,k} - gamma g f_{j,k} for k < N, and the last sample repeats
    the lead term of sample N: f_{j+1,N} = (1 - phi) f_{j,N} - gamma g f_{j,N-1}."""
    g, gamma, phi, n = 0.8, 0.5, 0.1, 6
    law = LearningLaw("p", FixedGains(gamma, 0.0), mode="previous", lead=1, forgetting=phi)
    lin = lti_trajectory(np.zeros((1, 1)), np.array([[g]]), np.eye(1), n, DT)
    le = LinearisedExperiment(lin, None, 1, False, np.arange(n + 1) * DT, "delay")
    tmap = learning_map_for(le, law)
    dense = tmap.dense()
    # without a Q-filter the figures drop the decoupled neutral sample N
    np.testing.assert_array_equal(tmap.dense(active=True), dense[:n, :n])
    expected = np.diag(np.full(n + 1, 1 - phi))
    expected[np.arange(n), np.arange(n)] -= gamma * g
    expected[n, n - 1] -= gamma * g
    np.testing.assert_array_equal(dense, expected)


@pytest.mark.parametrize(("method", "m", "cutoff", "order"),
                         [("filtfilt", 50, 5.0, 2), ("filtfilt", 201, 20.0, 3),
                          ("dct", 50, 5.0, 2), ("dct", 31, 100.0, 4)])
def test_q_filter_operator_against_scipy(method: str, m: int, cutoff: float, order: int
                                         ) -> None:
    from scipy.fft import dct, idct
    from scipy.signal import butter, filtfilt, freqz

    q = QFilter(cutoff, order, method)
    op = QFilterOperator(q, m, 1e-3)
    eye = np.eye(m)
    b, a = butter(order, cutoff / 500.0)
    if method == "filtfilt":
        dense = filtfilt(b, a, eye, axis=0, padlen=min(3 * max(len(a), len(b)), m - 1))
    else:  # C^T diag(|H|^2) C with C the orthonormal DCT-II, written out independently
        w = np.pi * np.arange(m) / m
        gains = np.abs(freqz(b, a, worN=w)[1]) ** 2
        c_mat = dct(eye, type=2, axis=0, norm="ortho")
        dense = idct(gains[:, None] * c_mat, type=2, axis=0, norm="ortho")
    # rounding of two evaluation orders, measured over the cases: 3.7e-14 (dense),
    # 5.4e-14 (adjoint), 1.2e-13 (apply, on unit-variance input); bounds ~10x
    np.testing.assert_allclose(op.dense(), dense, rtol=0, atol=4e-13)
    np.testing.assert_allclose(op.apply_adjoint(eye), dense.T, rtol=0, atol=5e-13)
    x = np.random.default_rng(3).standard_normal((m, 2))
    np.testing.assert_allclose(op.apply(x), q.apply(x, 1e-3), rtol=0, atol=1.2e-12)


def test_dct_filter_is_a_contraction_and_filtfilt_is_not() -> None:
    """The reason the designed experiment uses the DCT filter: on a finite trial
    filtfilt's odd padding amplifies the edges (||Q||_2 > 1), the DCT form never does."""
    m = 400
    for cutoff in (2.0, 10.0):
        dct_q = QFilterOperator(QFilter(cutoff, 2, "dct"), m, 1e-3).dense()
        ff_q = QFilterOperator(QFilter(cutoff, 2, "filtfilt"), m, 1e-3).dense()
        np.testing.assert_allclose(dct_q, dct_q.T, rtol=0, atol=1e-14)
        eig = np.linalg.eigvalsh(dct_q)
        assert eig.max() <= 1.0 + 1e-12 and eig.min() >= -1e-12  # |H|^2 in [0, 1]
        assert np.linalg.norm(ff_q, 2) > 1.5  # measured 3.1 (10 Hz) and 7.2 (2 Hz)
    ones = np.ones((m, 1))
    np.testing.assert_allclose(QFilter(2.0, 2, "dct").apply(ones, 1e-3), ones, atol=1e-12)


@pytest.mark.parametrize("law", LAWS, ids=[law.name for law in LAWS])
def test_the_numpy_sweeps_equal_the_compiled_ones(law: LearningLaw, monkeypatch) -> None:
    """Without a C compiler the map falls back to numpy sweeps: the same map and adjoint
    (mutation testing found the fallback untested, since the compiled path always ran)."""
    import ilc_cosim.analysis.learning_map as lm

    a, b, c = double_integrator(2.0, DT)
    assert lm._kernels() is not None  # the compiled sweeps exist here, so both are run
    compiled = _analysis_map(law, a, b, c, 30)
    dense_c = compiled.dense()
    size = compiled.n_samples * compiled.nu
    eye = np.eye(size).reshape(compiled.n_samples, compiled.nu, size)
    adj_c = compiled.apply_adjoint(eye).reshape(size, size)
    monkeypatch.setattr(lm, "_kernels", lambda: None)
    plain = _analysis_map(law, a, b, c, 30)
    # the same arithmetic in another order (C loops vs numpy matmul): measured up to
    # 5.4e-16 relative to max|T| over the laws; 5.4e-15 is 10x
    tol = 5.4e-15 * np.abs(dense_c).max()
    np.testing.assert_allclose(plain.dense(), dense_c, rtol=0, atol=tol)
    np.testing.assert_allclose(plain.apply_adjoint(eye).reshape(size, size), adj_c,
                               rtol=0, atol=tol)


@pytest.mark.parametrize("law", [law for law in LAWS if law.q_filter is None
                                 and law.lead <= 1], ids=lambda law: law.name)
def test_diagonal_blocks_are_those_of_the_dense_map(law: LearningLaw) -> None:
    a, b, c = double_integrator(2.0, DT)
    tmap = _analysis_map(law, a, b, c, 25)
    assert tmap.block_triangular()
    nu, n1 = tmap.nu, tmap.n_samples
    dense = tmap.dense().reshape(n1, nu, n1, nu)
    blocks = tmap.diagonal_blocks()
    assert blocks.shape == (n1, nu, nu)
    expected = np.stack([dense[k, :, k, :] for k in range(n1)])
    # the dense map's blocks come out of the sweeps, the closed form from the same
    # factors in the same order: measured exactly equal for every law here
    np.testing.assert_array_equal(blocks, expected)
    # T is block lower triangular: nothing above the diagonal
    for k in range(n1):
        assert not np.any(dense[k, :, k + 1:, :]), k
