"""Model-exchange FMUs as plants: the hand-written HardStop FMU (state and time events)
against closed forms and fmpy.simulate_fmu, and the project's own Robot3R FMU through its
<ModelExchange> interface against its co-simulation interface."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from ilc_cosim.exceptions import FmuError
from ilc_cosim.plants import FmuPlant

DT = 1e-3


def run(plant: FmuPlant, u: np.ndarray) -> np.ndarray:
    """Outputs at samples 0..N under the held inputs ``u`` (N, nu)."""
    y = np.zeros((len(u) + 1, len(plant.output_names)))
    plant.read(y[0])
    for k in range(len(u)):
        plant.step(u[k], DT)
        plant.read(y[k + 1])
    return y


def bounce(t: np.ndarray, a: float, top: float, e: float
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closed form: a mass from rest at 0 under constant acceleration ``a`` towards a stop
    at ``top``, restitution ``e`` (valid while it keeps bouncing): position, velocity,
    impacts so far."""
    pos, vel, hits = np.zeros_like(t), np.zeros_like(t), np.zeros_like(t)
    t_hit, v_hit = np.sqrt(2 * top / a), np.sqrt(2 * top * a)
    t0, x0, v0 = 0.0, 0.0, 0.0
    events = []
    while t_hit < t[-1] + 1:
        events.append((t0, x0, v0, t_hit))
        t0, x0, v0 = t_hit, top, -e * v_hit
        t_hit, v_hit = t0 + 2 * e * v_hit / a, e * v_hit
    for i, (t0, x0, v0, t1) in enumerate(events):
        sel = (t >= t0) & (t < t1)
        tau = t[sel] - t0
        pos[sel] = x0 + v0 * tau + 0.5 * a * tau**2
        vel[sel] = v0 + a * tau
        hits[sel] = i
    return pos, vel, hits


@pytest.mark.parametrize("solver", ["rk4", "cvode"])
def test_bouncing_mass_state_events_match_the_closed_form(hard_stop_fmu, solver) -> None:
    n = 3000
    with FmuPlant(hard_stop_fmu, inputs=["F"], outputs=["pos", "vel", "bounces"],
                  solver=solver, n_substeps=2, rtol=1e-10) as fp:
        assert fp.interface == "model_exchange" and not fp.supports_native
        y = run(fp, np.full((n, 1), 2.1))
        events = fp._me.events
    t = np.arange(n + 1) * DT
    pos, vel, hits = bounce(t, a=2.1, top=1.0, e=0.8)  # impacts at t = 0.976 s, 2.537 s
    assert events == 2
    np.testing.assert_array_equal(y[:, 2], hits)  # the Integer output, sample by sample
    err = np.max(np.abs(y[:, :2] - np.column_stack([pos, vel])))
    if solver == "rk4":
        # RK4 is exact on the quadratic flight; the impact time is bisected to 1e-12 s,
        # which the impact velocity (2 m/s) turns into ~1e-11: measured 1.0e-11
        assert err < 1e-10, err
    else:
        # CVode (its own root finding) at rtol 1e-10: measured 8.2e-10
        assert err < 8e-9, err


def test_time_event_fires_between_samples(hard_stop_fmu) -> None:
    t_kick = 0.5055  # between the samples 0.505 and 0.506
    params = {"t_kick": t_kick, "kick": 1.0, "pos_max": 10.0}
    with FmuPlant(hard_stop_fmu, inputs=["F"], outputs=["pos", "vel"], solver="rk4",
                  n_substeps=1, parameters=params) as fp:
        y = run(fp, np.zeros((1000, 1)))
    t = np.arange(1001) * DT
    exact = np.where(t > t_kick, t - t_kick, 0.0)
    # free flight after the jump at exactly t_kick: RK4 exact; measured 7.8e-16
    np.testing.assert_allclose(y[:, 0], exact, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(y[:, 1], (t > t_kick).astype(float))


def test_cvode_agrees_with_fmpy_simulate_fmu(hard_stop_fmu) -> None:
    """Our CVode against fmpy's own model-exchange loop (its CVode) on the same FMU."""
    import fmpy

    n = 3000
    sig = np.array([(0.0, 2.0), (n * DT, 2.0)], dtype=[("time", float), ("F", float)])
    ref = fmpy.simulate_fmu(str(hard_stop_fmu), stop_time=n * DT, output_interval=DT,
                            input=sig, output=["pos", "vel", "bounces"],
                            relative_tolerance=1e-10, record_events=False)
    with FmuPlant(hard_stop_fmu, inputs=["F"], outputs=["pos", "vel", "bounces"],
                  solver="cvode", rtol=1e-10) as fp:
        y = run(fp, np.full((n, 1), 2.0))
    assert len(ref) == n + 1
    np.testing.assert_array_equal(y[:, 2], ref["bounces"])
    # both CVode BDF at rtol 1e-10 with their own root finding: measured 1.25e-9
    diff = max(np.max(np.abs(y[:, 0] - ref["pos"])), np.max(np.abs(y[:, 1] - ref["vel"])))
    assert diff < 1e-8, diff


def test_zero_order_hold_input_matches_the_exact_discretisation(hard_stop_fmu) -> None:
    """A linear mass-spring (stop out of reach) under a sampled sine: exact ZOH solution."""
    m, c, k, n = 2.0, 0.5, 8.0, 2000
    a = np.array([[0, 1, 0], [-k / m, -c / m, 1 / m], [0, 0, 0]])
    phi = expm(a * DT)
    force = 3.0 * np.sin(2.0 * np.arange(n) * DT)[:, None] + 1.0
    s, exact = np.zeros(2), [np.zeros(2)]
    for f in force[:, 0]:
        s = phi[:2, :2] @ s + phi[:2, 2] * f
        exact.append(s)
    exact = np.array(exact)
    params = {"m": m, "c": c, "k": k, "pos_max": 100.0}
    errors = {}
    for solver in ("rk4", "euler", "cvode"):
        with FmuPlant(hard_stop_fmu, inputs=["F"], outputs=["pos", "vel"], solver=solver,
                      n_substeps=1, rtol=1e-8, parameters=params) as fp:
            errors[solver] = np.max(np.abs(run(fp, force) - exact))
    assert errors["rk4"] < 4e-12, errors  # RK4 local error O(dt^5): measured 4.9e-13
    # CVode restarts at every sample (the held input jumps): global error ~ N rtol;
    # measured 4.1e-5 at rtol 1e-8 over 2000 samples
    assert errors["cvode"] < 4e-4, errors
    assert errors["euler"] > 10 * errors["cvode"], errors  # first order: measured 2.5e-3


def test_robot3r_model_exchange_matches_co_simulation(build_robot3r_fmu) -> None:
    """The project's own FMU through <ModelExchange> (our RK4 on its der(x)) and through
    <CoSimulation> (its internal RK4): the same arithmetic by two paths."""
    from ilc_cosim.model import load_builtin_model

    model = load_builtin_model("robot3r")
    path = build_robot3r_fmu(2, 1)
    u = np.random.default_rng(1).normal(0.0, 20.0, (500, 3))
    kw = dict(inputs=model.input_names, outputs=model.output_names)
    with FmuPlant(path, **kw) as cs:
        assert cs.interface == "co_simulation"
        y_cs = run(cs, u)
    with FmuPlant(path, interface="model_exchange", solver="rk4", n_substeps=1, **kw) as me:
        assert me.interface == "model_exchange"
        y_me = run(me, u)
    with FmuPlant(path, interface="model_exchange", solver="cvode", rtol=1e-10, **kw) as me:
        y_cv = run(me, u)
    # same RK4 substep, evaluated by CasADi's rk4 vs our loop over der(x): measured 1.2e-14
    assert np.max(np.abs(y_me - y_cs)) < 1e-13
    # CVode at rtol 1e-10 vs the RK4 at 1 ms (whose own error dominates): measured 5.3e-7
    assert np.max(np.abs(y_cv - y_cs)) < 5e-6


def test_interface_choice_is_checked(thirdparty_fmus, hard_stop_fmu) -> None:
    with pytest.raises(FmuError, match="interface 'co_simulation' requested, but the FMU "
                       "offers model_exchange") as info:
        FmuPlant(hard_stop_fmu, inputs=["F"], outputs=["pos"], interface="co_simulation")
    assert str(hard_stop_fmu) in str(info.value)
    with pytest.raises(FmuError, match="solver: expected one of cvode, rk4, euler"):
        FmuPlant(hard_stop_fmu, inputs=["F"], outputs=["pos"], solver="rk45")


def test_state_snapshot_restores_a_model_exchange_plant(hard_stop_fmu) -> None:
    with FmuPlant(hard_stop_fmu, inputs=["F"], outputs=["pos", "vel"], solver="rk4") as fp:
        u = np.full((1200, 1), 2.0)
        run(fp, u[:500])
        state = fp.get_state()
        a = run(fp, u[500:])  # passes the impact at t = 1 s
        fp.set_state(state)
        b = run(fp, u[500:])
        fp.free_state(state)
    np.testing.assert_array_equal(a, b)  # deterministic replay, event included
