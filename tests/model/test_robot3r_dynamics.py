"""The 3R arm's Lagrangian CasADi model against independent derivations.

Layers (DESIGN.md, rule 7): closed forms (static torques of the stretched arm, tip
position, equations 7-8), an independent Newton-Euler derivation in numpy
(equations 9-10, ``newton_euler.py``), and conservation laws (energy).
"""

from __future__ import annotations

import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from casadi_models.robot3r import PARAMETERS, build_model, energy_function
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.model.discretise import step_function
from ilc_cosim.plants.casadi_plant import CasadiPlant

sys.path.insert(0, str(Path(__file__).resolve().parent))
from newton_euler import inverse_dynamics, static_torque_stretched  # noqa: E402

NAMES = tuple(v.name for v in PARAMETERS)
N_RANDOM = 50


@pytest.fixture(scope="module")
def model():
    return build_model()


def random_parameters(
    rng: np.random.Generator, n: int
) -> tuple[list[dict[str, float]], np.ndarray]:
    """``n`` random physical parameter sets, as dicts and as a (n_p, n) matrix."""
    sets = []
    for _ in range(n):
        r = rng.uniform(0.3, 1.5, 3)
        d = {"g": 9.8067, "m_pl": rng.uniform(0.0, 3.0)}
        d |= dict(zip(("m1", "m2", "m3"), rng.uniform(0.5, 5.0, 3), strict=True))
        d |= dict(zip(("r1", "r2", "r3"), r, strict=True))
        d |= dict(zip(("rc1", "rc2", "rc3"), rng.uniform(0.0, 1.0, 3) * r, strict=True))
        d |= dict(zip(("I1", "I2", "I3"), rng.uniform(0.01, 0.5, 3), strict=True))
        d |= dict(zip(("b1", "b2", "b3"), rng.uniform(0.0, 0.5, 3), strict=True))
        sets.append(d)
    matrix = np.array([[d[name] for name in NAMES] for d in sets]).T
    return sets, matrix


def random_states(rng: np.random.Generator, n: int) -> np.ndarray:
    """(6, n) states: q in [-pi, pi] rad, qd in [-3, 3] rad/s."""
    return np.vstack([rng.uniform(-np.pi, np.pi, (3, n)), rng.uniform(-3.0, 3.0, (3, n))])


def mass_matrix_function(model) -> ca.Function:
    """``(x, p) -> M(q)``, the model's effective mass matrix ``(d qdd / d tau)^-1``."""
    minv = ca.jacobian(model.ode[3:], model.u)
    return ca.Function("M", [model.x, model.p], [ca.inv(minv)])


# -- Newton-Euler vs Lagrange -------------------------------------------------------


def test_forward_dynamics_matches_newton_euler(model):
    rng = np.random.default_rng(20260613)
    sets, p = random_parameters(rng, N_RANDOM)
    x = random_states(rng, N_RANDOM)
    u = rng.uniform(-50.0, 50.0, (3, N_RANDOM))
    xdot = np.asarray(model.ode_function().map(N_RANDOM)(x, u, p))
    np.testing.assert_array_equal(xdot[:3], x[3:])
    rel = np.empty(N_RANDOM)
    for k in range(N_RANDOM):
        # tau_NE already includes the friction torque b * qd.
        tau = inverse_dynamics(x[:3, k], x[3:, k], xdot[3:, k], sets[k])
        rel[k] = np.max(np.abs(tau - u[:, k])) / max(1.0, np.max(np.abs(u[:, k])))
    # Measured max: 9.9e-14 (seed above): the README's "to 1e-13". Two derivations of the
    # same physics differ by rounding only; 1e-12 (10x) leaves room for another libm.
    print(f"Newton-Euler vs Lagrange: max relative torque difference {rel.max():.2e}")
    assert rel.max() < 1e-12


def test_mass_matrix_symmetric_positive_definite_and_matches_newton_euler(model):
    rng = np.random.default_rng(7)
    sets, p = random_parameters(rng, N_RANDOM)
    x = random_states(rng, N_RANDOM)
    mass = np.asarray(mass_matrix_function(model).map(N_RANDOM)(x, p)).reshape(3, N_RANDOM, 3)
    # Kinetic energy T = qd' M qd / 2 gives a second, Lagrangian-side estimate.
    xs, ps = ca.SX.sym("x", 6), ca.SX.sym("p", len(NAMES))
    kinetic, _ = energy_function()(xs, ps)
    hess = ca.Function("H", [xs, ps], [ca.hessian(kinetic, xs[3:])[0]]).map(N_RANDOM)
    mass_t = np.asarray(hess(x, p)).reshape(3, N_RANDOM, 3)
    for k in range(N_RANDOM):
        m = mass[:, k, :]
        scale = np.max(np.abs(m))
        # tolerances 10x the measured maxima over the 50 sets (seed 7), relative to max|M|:
        # symmetry 7.2e-15, Hessian of T 8.3e-14, Newton-Euler columns 8.3e-14
        np.testing.assert_allclose(m, m.T, rtol=0, atol=7e-14 * scale)
        assert np.linalg.eigvalsh(0.5 * (m + m.T)).min() > 0
        np.testing.assert_allclose(mass_t[:, k, :], m, rtol=0, atol=8e-13 * scale)
        # Column j of M is the Newton-Euler torque for qdd = e_j at rest, minus gravity.
        q, zero = x[:3, k], np.zeros(3)
        gravity = inverse_dynamics(q, zero, zero, sets[k])
        m_ne = np.column_stack(
            [inverse_dynamics(q, zero, e, sets[k]) - gravity for e in np.eye(3)]
        )
        np.testing.assert_allclose(m_ne, m, rtol=0, atol=8e-13 * scale)


def test_gravity_torque_of_stretched_arm(model):
    rng = np.random.default_rng(3)
    sets, p = random_parameters(rng, 10)
    default = dict(zip(NAMES, model.parameter_vector(), strict=True))
    sets.append(default)
    p = np.column_stack([p, [default[n] for n in NAMES]])
    # Paper values, no payload: g * (4*0.5 + 3*1.5 + 3*2.4, 3*0.5 + 3*1.4, 3*0.4).
    np.testing.assert_allclose(
        static_torque_stretched(default), 9.8067 * np.array([13.7, 5.7, 1.2]), rtol=1e-14
    )
    xs, ps = ca.SX.sym("x", 6), ca.SX.sym("p", len(NAMES))
    _, potential = energy_function()(xs, ps)
    dv_dq = ca.Function("dV", [xs, ps], [ca.gradient(potential, xs[:3])])
    ode = model.ode_function()
    mass = mass_matrix_function(model)
    rest = np.zeros(6)
    for k, d in enumerate(sets):
        expected = static_torque_stretched(d)
        tol = 1e-12 * max(1.0, np.max(np.abs(expected)))
        np.testing.assert_allclose(np.asarray(dv_dq(rest, p[:, k])).ravel(), expected,
                                   rtol=0, atol=tol)
        np.testing.assert_allclose(inverse_dynamics(np.zeros(3), np.zeros(3), np.zeros(3), d),
                                   expected, rtol=0, atol=tol)
        # Holding torque in, no acceleration out (residual measured as a torque M qdd).
        qdd = np.asarray(ode(rest, expected, p[:, k])).ravel()[3:]
        residual = np.asarray(mass(rest, p[:, k])) @ qdd
        np.testing.assert_allclose(residual, 0.0, rtol=0, atol=tol)


# -- energy -------------------------------------------------------------------------


def _simulate(model, x0: np.ndarray, p: np.ndarray, dt: float, n: int) -> np.ndarray:
    """(6, n + 1) states of ``n`` zero-torque RK4 steps (n_substeps = 1)."""
    sim = step_function(model, 1).mapaccum("sim", n)
    return np.hstack([x0[:, None], np.asarray(sim(x0, np.zeros(3), p, dt))])


def _energy(x: np.ndarray, p: np.ndarray) -> np.ndarray:
    kinetic, potential = energy_function().map(x.shape[1])(x, p)
    return np.asarray(kinetic + potential).ravel()


def _hanging_potential(d: dict[str, float]) -> float:
    """Potential energy (J) of the arm hanging straight down, its minimum."""
    return -d["g"] * (
        d["m1"] * d["rc1"]
        + d["m2"] * (d["r1"] + d["rc2"])
        + d["m3"] * (d["r1"] + d["r2"] + d["rc3"])
        + d["m_pl"] * (d["r1"] + d["r2"] + d["r3"])
    )


def test_energy_conserved_without_torque_and_friction(model, record_property):
    p = model.parameter_vector()
    x0 = np.array([0.3, -0.5, 0.8, 0.0, 0.0, 0.0])
    x = _simulate(model, x0, p, dt=1e-3, n=10_000)
    energy = _energy(x, p)
    # Scale: the energy available above the rest (hanging) configuration.
    scale = energy[0] - _hanging_potential(dict(zip(NAMES, p, strict=True)))
    drift = np.max(np.abs(energy - energy[0])) / scale
    record_property("relative_energy_drift_10s_1ms", drift)
    print(f"relative energy drift over 10 s at dt = 1 ms: {drift:.3e}")
    # RK4's global error is O(T h^4): measured drift 1.4e-7 at h = 1 ms, 1.5e-6 at 2 ms
    # and 4.5e-5 at 4 ms (the arm whips up to ~42 rad/s, so the asymptotic ratio 16 is
    # only approached). Extrapolating 2 ms -> 1 ms by h^4 gives ~1e-7; the bound 1e-6
    # leaves a ~7x margin, while a first- or second-order error (a wrong RK4 weight, a
    # missing Coriolis term) would show up as 1e-3 or more.
    assert drift < 1e-6


def test_energy_decreases_with_friction(model):
    overrides = {"b1": 0.3, "b2": 0.2, "b3": 0.1, "m_pl": 1.0}
    p = model.parameter_vector(overrides)
    b = np.array([overrides["b1"], overrides["b2"], overrides["b3"]])
    dt = 1e-3
    x = _simulate(model, np.array([0.3, -0.5, 0.8, 0.5, -1.0, 1.0]), p, dt=dt, n=10_000)
    energy = _energy(x, p)
    power = -(b[:, None] * x[3:] ** 2).sum(axis=0)  # W, dE/dt = -sum(b qd^2)
    assert np.all(np.diff(energy) < 0)
    # Power balance: E(t) - E(0) = integral of the friction power (trapezoid, O(dt^2)).
    dissipated = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * dt)])
    lost = energy[0] - energy[-1]
    assert lost > 10.0
    np.testing.assert_allclose(energy - energy[0], dissipated, rtol=0, atol=1e-5 * lost)


def test_casadi_plant_follows_step_map(model):
    x0 = {"q1": 0.3, "q2": -0.5, "q3": 0.8}
    plant = CasadiPlant(model, initial_state=x0)
    n = 300
    expected = _simulate(model, model.initial_state(x0), plant.p, dt=1e-3, n=n)
    out = np.empty(model.ny)
    for _ in range(n):
        plant.step(np.zeros(3), 1e-3)
    plant.read(out)
    np.testing.assert_allclose(out[:6], expected[:, -1], rtol=1e-13, atol=1e-13)


# -- tip kinematics (equations 7-8) -------------------------------------------------


def test_tip_position_equations_7_8(model):
    rng = np.random.default_rng(11)
    sets, p = random_parameters(rng, N_RANDOM)
    x = random_states(rng, N_RANDOM)
    y = np.asarray(model.output_function().map(N_RANDOM)(x, np.zeros((3, N_RANDOM)), p))
    np.testing.assert_array_equal(y[:6], x)
    r = np.array([[d["r1"], d["r2"], d["r3"]] for d in sets]).T
    phi = np.cumsum(x[:3], axis=0)
    np.testing.assert_allclose(y[6], (r * np.cos(phi)).sum(axis=0), rtol=0, atol=1e-14)
    np.testing.assert_allclose(y[7], (r * np.sin(phi)).sum(axis=0), rtol=0, atol=1e-14)


def test_tip_at_q0_is_paper_initial_position(model):
    y = np.asarray(model.output_function()(np.zeros(6), np.zeros(3), model.parameter_vector()))
    assert model.output_names[6:] == ("x", "y")
    np.testing.assert_allclose(y.ravel()[6:], [2.8, 0.0], rtol=0, atol=1e-15)


# -- parameter validation -----------------------------------------------------------


def test_unknown_parameter_is_rejected_with_close_matches(model):
    with pytest.raises(ConfigError, match="no parameter named 'nope'.*expected one of: m1"):
        model.parameter_vector({"nope": 1})
    with pytest.raises(ConfigError, match="'mpl'; close matches: m_pl"):
        model.parameter_vector({"mpl": 1.0})


@pytest.mark.parametrize("name", ["m1", "m2", "m3", "m_pl"])
def test_negative_mass_is_rejected(model, name):
    with pytest.raises(ConfigError, match=rf"{name}.*expected >= 0.0, got -0.5"):
        model.parameter_vector({name: -0.5})


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_non_finite_parameter_is_rejected(model, value):
    with pytest.raises(ConfigError, match="non-finite"):
        model.parameter_vector({"I2": value})


def test_zero_inertia_is_refused_so_the_mass_matrix_stays_positive_definite() -> None:
    from ilc_cosim.exceptions import ConfigError
    from ilc_cosim.model import load_builtin_model

    model = load_builtin_model("robot3r")
    with pytest.raises(ConfigError, match=r"I3.*expected > 0"):
        model.parameter_vector({"m3": 0.0, "I3": 0.0, "m_pl": 0.0})
    # massless links with positive inertia are fine: finite accelerations
    p = model.parameter_vector({"m3": 0.0, "m_pl": 0.0, "I3": 1e-3})
    xdot = np.asarray(model.ode_function()(np.array([0.3, -0.5, 0.8, 0, 0, 0]),
                                           np.zeros(3), p)).ravel()
    assert np.all(np.isfinite(xdot))
