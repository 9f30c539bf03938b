"""Linearisation: mapped Jacobians, ZOH of the continuous linearisation vs RK4 step Jacobians."""

from __future__ import annotations

import numpy as np
import pytest

from ilc_cosim.analysis import (
    linearise_along,
    lti_continuous,
    lti_discrete,
    lti_rk4,
    reference_states,
    simulate_inputs,
)
from ilc_cosim.model import load_builtin_model, step_jacobian_function

ROWS = ("q1", "q2", "q3", "qd1", "qd2", "qd3")


@pytest.fixture(scope="module")
def arm():
    model = load_builtin_model("robot3r")
    return model, model.parameter_vector()


def _gravity_equilibrium(model, p, q):
    x = np.r_[q, 0.0, 0.0, 0.0]
    _, u = reference_states(model, ROWS[:3], ROWS[3:], np.tile(q, (3, 1)), np.zeros((3, 3)),
                            p, 1e-3)
    return x, u[0]


def test_mapped_jacobians_equal_pointwise(arm) -> None:
    model, p = arm
    dt, n = 1e-3, 50
    rng = np.random.default_rng(0)
    u = rng.standard_normal((n, 3)) * 5
    x = simulate_inputs(model, np.r_[0.1, 0.2, -0.3, 0, 0, 0], u, p, dt, 2)
    lin = linearise_along(model, x, u, p, dt, ROWS, n_substeps=2)
    f = step_jacobian_function(model, 2)
    for k in (0, 17, n - 1):
        xf, a, b = f(x[k], u[k], p, dt)
        np.testing.assert_allclose(lin.A[k], np.asarray(a), rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(lin.B[k], np.asarray(b), rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(np.asarray(xf).ravel(), x[k + 1], rtol=1e-13, atol=1e-15)
    np.testing.assert_array_equal(lin.C[0], np.eye(6))


def test_reference_states_inverse_dynamics_tracks(arm) -> None:
    model, p = arm
    dt = 1e-3
    t = np.arange(0, 0.2 + dt / 2, dt)
    r = np.c_[np.sin(t), 0.5 * t**2, np.cos(t) - 1]
    rd = np.c_[np.cos(t), t, -np.sin(t)]
    x, u = reference_states(model, ROWS[:3], ROWS[3:], r, rd, p, dt)
    xs = simulate_inputs(model, x[0], u, p, dt)
    assert np.abs(xs[:, :3] - r).max() < 1e-5


def test_zoh_of_continuous_linearisation_matches_rk4_step(arm) -> None:
    """At an equilibrium, exp(A dt) and the RK4 step Jacobian differ by O(dt^5) per step."""
    model, p = arm
    x0, u0 = _gravity_equilibrium(model, p, np.array([0.3, -0.4, 0.5]))
    assert np.abs(np.asarray(model.ode_function()(x0, u0, p))).max() < 1e-9
    errs = []
    for dt in (0.02, 0.01, 0.005):
        d = lti_discrete(model, x0, u0, p, ROWS, dt)
        r4 = lti_rk4(model, x0, u0, p, ROWS, dt)
        assert d.dt == r4.dt == dt
        errs.append(max(np.abs(d.A - r4.A).max(), np.abs(d.B - r4.B).max()))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 3.8), orders  # at least O(dt^4), in practice ~5
    c = lti_continuous(model, x0, u0, p, ROWS)
    np.testing.assert_allclose(c.C, np.eye(6))
