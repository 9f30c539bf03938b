"""Linearising FMUs without a symbolic model: state / pulse identification, directional
derivatives, and the convergence report of a third-party FMU against the master.

Measured (N = 40 steps of 1 ms on the Robot3R FMU, central differences, default eps):
state and pulse identification give the same G (deterministic FMU), 4e-11 relative to
the exact lifted plant of the CasADi model. Directional derivatives equal the CasADi
continuous Jacobians exactly (same generated code); their trapezoidal ZOH discretisation
differs from the exact RK4 step Jacobians by O(dt^3) in A (1.6e-6 at 1 ms) and O(dt^2)
relative in B (2.9e-8), G by 1.8e-6 relative.
"""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from ilc_cosim.analysis import (
    IlcOperator,
    analyze_experiment,
    analyze_fmu_law,
    dense_trial_operator,
    gain_matrices,
    identify_lifted_plant,
    lifted_dense,
    linearise_along,
    linearise_fmu_along,
    simulate_inputs,
)
from ilc_cosim.config import parse_experiment
from ilc_cosim.exceptions import FmuError
from ilc_cosim.master.experiment import run_experiment
from ilc_cosim.model import load_builtin_model

MODEL = load_builtin_model("robot3r")
THIRDPARTY = Path(__file__).parents[1] / "data" / "thirdparty"
DT, N = 1e-3, 40


@pytest.fixture(scope="module")
def robot_fmu() -> Path:
    from ilc_cosim.export import ensure_fmu

    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler")
    return ensure_fmu("robot3r")


@pytest.fixture(scope="module")
def mass_spring_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The hand-written third-party MassSpring FMU (as in tests/conftest.py)."""
    import fmpy

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    root = tmp_path_factory.mktemp("mass_spring")
    lib = root / "MassSpring.so"
    subprocess.run([cc, "-O2", "-fPIC", "-shared", f"-I{Path(fmpy.__file__).parent / 'c-code'}",
                    str(THIRDPARTY / "mass_spring.c"), "-o", str(lib)],
                   check=True, capture_output=True)
    out = root / "MassSpring.fmu"
    with zipfile.ZipFile(out, "w") as zf:
        zf.write(THIRDPARTY / "modelDescription.xml", "modelDescription.xml")
        zf.write(lib, f"binaries/{fmpy.platform}/MassSpring.so")
    return out


def nominal_input(n: int = N, dt: float = DT) -> np.ndarray:
    t = np.arange(n) * dt
    return np.column_stack([80 + 30 * np.sin(5 * t), 40 * np.cos(3 * t), 5 + 2 * t])


def exact_robot(u: np.ndarray, dt: float = DT):
    p = MODEL.parameter_vector({})
    x = simulate_inputs(MODEL, np.zeros(MODEL.nx), u, p, dt)
    return linearise_along(MODEL, x, u, p, dt, MODEL.state_names), p


def robot_plant(path: Path):
    from ilc_cosim.plants import FmuPlant

    return FmuPlant(path, inputs=MODEL.input_names, outputs=MODEL.state_names)


@pytest.mark.parametrize("method", ["state", "pulse"])
def test_identified_lifted_plant_matches_exact_casadi(robot_fmu, method) -> None:
    u = nominal_input()
    lin, _ = exact_robot(u)
    g_exact = lifted_dense(lin)
    with robot_plant(robot_fmu) as fp:
        g, info = identify_lifted_plant(fp, u, DT, method=method, check=False)
    assert info["method"] == method
    assert g.shape == g_exact.shape == (N * 6, N * 3)
    # measured 4.2e-11 (both methods): central differences with eps = 1e-3 max|u|
    rel = np.max(np.abs(g - g_exact)) / np.max(np.abs(g_exact))
    assert rel < 1e-8, rel
    if method == "pulse":
        assert info["causality_violation"] == 0.0  # deterministic from reset
        assert info["steps"] == 2 * 3 * N * N
    else:
        assert info["steps"] == N + 3 * N * (N + 1)


def test_auto_method_and_state_refused_without_state_access(mass_spring_fmu) -> None:
    from ilc_cosim.plants import FmuPlant

    with FmuPlant(mass_spring_fmu, inputs=["F"], outputs=["pos"]) as fp:
        _, info = identify_lifted_plant(fp, np.zeros((5, 1)), 0.01)
        assert info["method"] == "batched"  # LTI: the batched result passes its check
        with pytest.raises(FmuError, match="state"):
            identify_lifted_plant(fp, np.zeros((5, 1)), 0.01, method="state")
        with pytest.raises(FmuError, match="directional derivatives|no states"):
            linearise_fmu_along(fp, np.zeros((5, 1)), 0.01)


def test_directional_derivative_linearisation_matches_casadi(robot_fmu) -> None:
    jf = ca.Function("j", [MODEL.x, MODEL.u, MODEL.p],
                     [ca.jacobian(MODEL.ode, MODEL.x), ca.jacobian(MODEL.ode, MODEL.u)])
    errors = {}
    with robot_plant(robot_fmu) as fp:
        for dt in (2e-3, 1e-3):
            n = int(round(0.04 / dt))
            u = nominal_input(n, dt)
            lin, p = exact_robot(u, dt)
            fl = linearise_fmu_along(fp, u, dt)
            assert np.max(np.abs(fl.lin.x - lin.x)) <= 1e-12  # FMU and CasADi: same RK4
            for k in range(n + 1):
                a, b = (np.array(m) for m in jf(lin.x[k], u[min(k, n - 1)], p))
                assert np.max(np.abs(fl.a_cont[k] - a)) <= 1e-10 * (1 + np.max(np.abs(a)))
                assert np.max(np.abs(fl.b_cont[k] - b)) <= 1e-10 * (1 + np.max(np.abs(b)))
            np.testing.assert_allclose(fl.lin.C, lin.C, atol=1e-14)
            errors[dt] = (np.max(np.abs(fl.lin.A - lin.A)),
                          np.max(np.abs(fl.lin.B - lin.B)) / np.max(np.abs(lin.B)),
                          np.max(np.abs(lifted_dense(fl.lin) - lifted_dense(lin)))
                          / np.max(np.abs(lifted_dense(lin))))
    a_err, b_err, g_err = errors[1e-3]
    # measured at 1 ms: 1.65e-6, 2.9e-8, 1.8e-6 (trapezoidal ZOH vs RK4 step Jacobians)
    assert a_err < 5e-6 and b_err < 1e-7 and g_err < 5e-6, errors
    # orders: A error O(dt^3) (ratio 8 when dt halves), relative B error O(dt^2) (ratio 4)
    assert errors[2e-3][0] / a_err == pytest.approx(8.0, rel=0.15)
    assert errors[2e-3][1] / b_err == pytest.approx(4.0, rel=0.15)


@pytest.mark.parametrize(("current", "previous", "lead"),
                         [(False, True, 1), (False, True, 0), (True, False, 0), (True, True, 1)])
def test_dense_operator_equals_ltv_operator(current, previous, lead) -> None:
    lin, _ = exact_robot(nominal_input(20))
    k = gain_matrices([500.0, 200.0, 50.0], [25.0, 8.0, 1.5], lin.n_steps + 1)
    op = IlcOperator(lin, k, current, previous, lead)
    t = dense_trial_operator(lifted_dense(lin), k, current=current, previous=previous,
                             lead=lead)
    np.testing.assert_allclose(t, op.dense(), rtol=1e-10, atol=1e-12)


# -- the third-party MassSpring FMU -----------------------------------------------------
M_, C_, K_ = 1.0, 0.5, 4.0


def mass_spring_markov(n: int, dt: float, nsub: int = 10) -> np.ndarray:
    """Markov parameters C A^k B of mass_spring.c's RK4 (nsub substeps, input held)."""
    a = np.array([[0.0, 1.0], [-K_ / M_, -C_ / M_]])
    b = np.array([0.0, 1.0 / M_])
    z = a * (dt / nsub)
    eye = np.eye(2)
    r = eye + z + z @ z / 2 + z @ z @ z / 6 + z @ z @ z @ z / 24
    gam = (dt / nsub) * (eye + z / 2 + z @ z / 6 + z @ z @ z / 24) @ b
    ad, bd = np.linalg.matrix_power(r, nsub), sum(np.linalg.matrix_power(r, i) @ gam
                                                  for i in range(nsub))
    out, col = [], bd
    for _ in range(n):
        out.append(col)
        col = ad @ col
    return np.array(out)  # (n, 2): rows pos, vel


def mass_spring_config(fmu: Path, law: dict, velocities: list[str], duration: float = 0.5):
    return parse_experiment({
        "name": "mass_spring", "iterations": 6, "stop": {"divergence_factor": 1e12},
        "plant": {"fmu": str(fmu), "inputs": ["F"], "outputs": ["pos"],
                  "velocities": velocities, "monitor": [],
                  "parameters": {"m": M_, "c": C_, "k": K_, "pos0": 0.0}},
        "trial": {"duration": duration, "step": 0.01},
        "reference": {"signals": {"pos": "0.1*(1 - cos(2*pi*t))"}},
        "laws": [{"name": "l", "type": "pd", **law}],
    })


def test_pulse_identification_recovers_mass_spring_markov_parameters(mass_spring_fmu) -> None:
    from ilc_cosim.plants import FmuPlant

    n, dt = 30, 0.01
    markov = mass_spring_markov(n, dt)
    with FmuPlant(mass_spring_fmu, inputs=["F"], outputs=["pos", "vel"],
                  parameters={"m": M_, "c": C_, "k": K_, "pos0": 0.0}) as fp:
        u = 0.3 * np.sin(np.arange(n)[:, None])
        g, info = identify_lifted_plant(fp, u, dt)
    assert info["method"] == "batched"  # auto: LTI, so the batched result is kept
    g = g.reshape(n, 2, n)
    for s in (0, 7, n - 1):  # every column is the same shifted impulse response (LTI)
        np.testing.assert_allclose(g[s:, :, s], markov[: n - s], rtol=1e-7, atol=1e-13)
        assert np.all(g[:s, :, s] == 0.0)


@pytest.mark.parametrize(
    ("law", "velocities"),
    [({"mode": "previous", "lead": 1, "kp": 5.0, "kd": 0.0}, []),
     ({"mode": "current", "kp": 20.0, "kd": 10.0}, ["vel"]),
     ({"mode": "current", "kp": 20.0, "kd": 10.0}, [])],
    ids=["previous-P", "current-PD-velocity", "current-PD-difference"],
)
def test_report_predicts_the_masters_contraction_on_mass_spring(
    mass_spring_fmu, law, velocities
) -> None:
    cfg = mass_spring_config(mass_spring_fmu, law, velocities)
    (report,) = analyze_experiment(cfg)  # plant.fmu: identified, not linearised
    assert "identified by 'batched'" in report.linearisation
    n = 50
    if law["mode"] == "previous":
        # diagonal blocks 1 - kp C B, C B the first Markov parameter (analytic)
        cb = mass_spring_markov(1, 0.01)[0, 0]
        assert report.spectral_radius == pytest.approx(abs(1 - 5.0 * cb), rel=1e-8)
    else:
        assert report.spectral_radius == pytest.approx(1.0, abs=1e-12)
    trials = run_experiment(cfg, quiet=True, keep_trials=True).laws[0].trials
    du = np.diff(np.array([tr.u[:n, 0] for tr in trials]), axis=0)
    ratios = np.linalg.norm(du[1:], axis=1) / np.linalg.norm(du[:-1], axis=1)
    # the identified T propagates the master's input changes: u_{j+1}-u_j = T (u_j-u_{j-1})
    lr = analyze_fmu_law(cfg, cfg.laws[0])
    assert lr.norm_bound == pytest.approx(report.norm_bound, rel=1e-12)
    t_pred = _operator(cfg, n)
    for j in range(1, len(du)):
        np.testing.assert_allclose(t_pred @ du[j - 1], du[j], rtol=0,
                                   atol=1e-9 * np.abs(du[j]).max())  # measured 1e-13
    assert np.all(ratios <= report.norm_bound * (1 + 1e-6)), (ratios, report.norm_bound)


def _operator(cfg, n: int) -> np.ndarray:
    from ilc_cosim.analysis.dense import finite_difference_rates
    from ilc_cosim.analysis.fmu_linearise import identify_experiment
    from ilc_cosim.analysis.verdict import zero_error_gains

    law = cfg.laws[0]
    g, _ = identify_experiment(cfg)
    kp, kd = zero_error_gains(law, 1)
    if not cfg.plant.velocities and kd[0] != 0:
        g = finite_difference_rates(g, 1, cfg.trial.step)
    k = gain_matrices(kp, kd if g.shape[0] == 2 * n else None, n + 1)
    return dense_trial_operator(g, k, current=law.acts_in_trial,
                                previous=law.learns_between_trials, lead=law.lead)


def test_truncation_is_an_assumption(mass_spring_fmu) -> None:
    cfg = mass_spring_config(mass_spring_fmu, {"mode": "previous", "lead": 1, "kp": 5.0,
                                               "kd": 0.0}, [])
    rep = analyze_fmu_law(cfg, cfg.laws[0], max_samples=20)
    assert any("truncated to its first 20 of 50 steps" in a for a in rep.assumptions)
    assert rep.curves["block_radii"].shape == (20,)
