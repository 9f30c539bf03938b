"""The RK4 step map of ``ilc_cosim.model.discretise`` on the 3R arm."""

from __future__ import annotations

import numpy as np
import pytest

from casadi_models.robot3r import build_model
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.model.discretise import rk4_substep, step_function, step_jacobian_function
from ilc_cosim.plants.casadi_plant import CasadiPlant

X0 = np.array([0.3, -0.5, 0.8, 0.5, -1.0, 1.0])
U0 = np.array([3.0, -2.0, 1.0])


@pytest.fixture(scope="module")
def model():
    return build_model()


@pytest.fixture(scope="module")
def params(model):
    return model.parameter_vector({"m_pl": 0.5, "b1": 0.1, "b2": 0.1, "b3": 0.1})


@pytest.mark.parametrize("n_substeps", [1, 3])
def test_step_jacobians_match_central_differences(model, params, n_substeps):
    dt, eps = 0.01, 1e-6
    _, a, b = (np.asarray(v) for v in step_jacobian_function(model, n_substeps)(X0, U0, params, dt))
    # All 2 * (6 + 3) perturbed evaluations in one mapped call.
    dx = np.hstack([eps * np.eye(6), -eps * np.eye(6), np.zeros((6, 6))])
    du = np.hstack([np.zeros((3, 12)), eps * np.eye(3), -eps * np.eye(3)])
    xf = np.asarray(
        step_function(model, n_substeps).map(18)(X0[:, None] + dx, U0[:, None] + du, params, dt)
    )
    a_fd = (xf[:, 0:6] - xf[:, 6:12]) / (2 * eps)
    b_fd = (xf[:, 12:15] - xf[:, 15:18]) / (2 * eps)
    # Central differences: truncation O(eps^2) ~ 1e-12, rounding ~ 1e-16 / eps = 1e-10.
    np.testing.assert_allclose(a, a_fd, rtol=0, atol=1e-7)
    np.testing.assert_allclose(b, b_fd, rtol=0, atol=1e-7)
    assert np.max(np.abs(b)) > 1e-3  # B is not trivially zero


def test_step_jacobian_function_value_is_step_function(model, params):
    xf, _, _ = step_jacobian_function(model, 2)(X0, U0, params, 0.01)
    expected = step_function(model, 2)(X0, U0, params, 0.01)
    np.testing.assert_array_equal(np.asarray(xf), np.asarray(expected))


def test_rk4_is_fourth_order(model, params):
    horizon = 0.5  # s
    u = np.array([60.0, 20.0, 5.0])  # N.m, roughly holding the arm against gravity
    step = step_function(model, 1)

    def final_state(h: float) -> np.ndarray:
        n = round(horizon / h)
        return np.asarray(step.mapaccum("sim", n)(X0, u, params, h))[:, -1]

    reference = final_state(horizon / 8000)  # its error is ~(1/80)^4 of h = 5 ms's
    steps = [0.01, 0.005, 0.0025]
    errors = [np.max(np.abs(final_state(h) - reference)) for h in steps]
    ratios = [errors[i] / errors[i + 1] for i in range(len(steps) - 1)]
    # Measured: errors 1.2e-7, 7.8e-9, 4.9e-10; ratios 15.9, 15.9.
    for ratio in ratios:
        assert 12.0 <= ratio <= 20.0, (errors, ratios)


def test_substeps_equal_repeated_steps(model, params):
    dt = 0.01
    one = step_function(model, 1)
    two_halves = one(one(X0, U0, params, dt / 2), U0, params, dt / 2)
    np.testing.assert_allclose(
        np.asarray(step_function(model, 2)(X0, U0, params, dt)), np.asarray(two_halves),
        rtol=1e-14, atol=1e-14,
    )
    np.testing.assert_allclose(
        np.asarray(one(X0, U0, params, dt)), np.asarray(rk4_substep(model)(X0, U0, params, dt)),
        rtol=1e-14, atol=1e-14,
    )


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
@pytest.mark.parametrize(
    "factory",
    [step_function, step_jacobian_function, lambda m, n: CasadiPlant(m, n_substeps=n)],
    ids=["step_function", "step_jacobian_function", "CasadiPlant"],
)
def test_bad_substeps_raise_config_error(model, factory, bad):
    with pytest.raises(ConfigError, match=r"n_substeps: expected an integer >= 1"):
        factory(model, bad)
