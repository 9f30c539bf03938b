"""The exported Robot3R FMU stepped by FmuPlant against CasadiPlant (same RK4 arithmetic)."""

from __future__ import annotations

import casadi as ca
import fmpy
import numpy as np
import pytest
from fmu_helpers import run_trial, torque

from ilc_cosim.exceptions import FmuError
from ilc_cosim.model import load_builtin_model
from ilc_cosim.plants import FmuPlant
from ilc_cosim.plants.casadi_plant import CasadiPlant

MODEL = load_builtin_model("robot3r")
VERSIONS = [2, 3]


def fmu_plant(path, **kw) -> FmuPlant:
    return FmuPlant(path, inputs=MODEL.input_names, outputs=MODEL.output_names, **kw)


@pytest.mark.parametrize("fmi_version", VERSIONS)
@pytest.mark.parametrize("n_substeps", [1, 2])
def test_fmu_reproduces_casadi_plant(build_robot3r_fmu, fmi_version, n_substeps):
    # n_substeps=2 comes once from the exported default and once from the parameter
    path = build_robot3r_fmu(fmi_version, n_substeps if fmi_version == 2 else 1)
    params = {"n_substeps": n_substeps} if fmi_version == 3 else None
    with fmu_plant(path, parameters=params) as fp:
        y_fmu = run_trial(fp, 10.0, 1e-3)
    y_ref = run_trial(CasadiPlant(MODEL, n_substeps=n_substeps), 10.0, 1e-3)
    assert np.all(np.isfinite(y_fmu))
    assert np.ptp(y_ref[:, 0]) > 1.0  # the arm really moves
    # the FMU runs CasADi's generated C of the same RK4 substep: bit for bit (fmus/README)
    np.testing.assert_array_equal(y_fmu, y_ref)


@pytest.mark.parametrize("fmi_version", VERSIONS)
def test_simulate_fmu_with_input_array_agrees(build_robot3r_fmu, fmi_version):
    dt, duration = 1e-3, 2.0
    t = np.arange(0.0, duration + dt / 2, dt)
    u = np.array([torque(tk) for tk in t])
    signals = np.array(list(zip(t, *u.T, strict=True)),
                       dtype=[("time", float)] + [(n, float) for n in MODEL.input_names])
    res = fmpy.simulate_fmu(str(build_robot3r_fmu(fmi_version)), stop_time=duration,
                            step_size=dt, output_interval=dt, input=signals,
                            output=list(MODEL.output_names))
    y_ref = run_trial(CasadiPlant(MODEL), duration, dt)
    y_sim = np.column_stack([res[n] for n in MODEL.output_names])
    assert y_sim.shape == y_ref.shape
    # fmpy's step sizes are differences of communication points (rounding), hence 1e-9
    assert np.max(np.abs(y_sim - y_ref)) <= 1e-9


@pytest.mark.parametrize("fmi_version", VERSIONS)
def test_parameters_and_start_values_match_casadi_plant(build_robot3r_fmu, fmi_version):
    params = {"m_pl": 1.5, "b1": 0.3}
    with fmu_plant(build_robot3r_fmu(fmi_version), parameters=params,
                   start_values={"q1_0": 0.4, "qd2_0": -0.2}) as fp:
        y_fmu = run_trial(fp, 2.0)
    y_ref = run_trial(CasadiPlant(MODEL, parameters=params,
                                  initial_state={"q1": 0.4, "qd2": -0.2}), 2.0)
    y_default = run_trial(CasadiPlant(MODEL), 2.0)
    assert y_fmu[0, 0] == 0.4
    assert np.max(np.abs(y_fmu - y_default)) > 0.1
    np.testing.assert_array_equal(y_fmu, y_ref)  # bit for bit, as above (measured 0.0)


@pytest.mark.parametrize("fmi_version", VERSIONS)
def test_reset_gives_identical_trials(build_robot3r_fmu, fmi_version):
    with fmu_plant(build_robot3r_fmu(fmi_version), parameters={"b2": 0.1},
                   start_values={"q2_0": 0.2}) as fp:
        first = run_trial(fp, 1.0)
        fp.reset()
        assert fp.t == 0.0
        second = run_trial(fp, 1.0)
    assert np.array_equal(first, second)
    assert first[0, 1] == 0.2


@pytest.mark.parametrize("fmi_version", VERSIONS)
def test_get_set_state_reproduces_trajectory_bitwise(build_robot3r_fmu, fmi_version):
    with fmu_plant(build_robot3r_fmu(fmi_version)) as fp:
        run_trial(fp, 0.5)
        state = fp.get_state()
        t_state = fp.t
        shift = 0.5
        tail = run_trial(fp, 0.5, u_fn=lambda t: torque(t + shift))
        fp.set_state(state)
        assert fp.t == t_state
        again = run_trial(fp, 0.5, u_fn=lambda t: torque(t + shift))
    assert np.array_equal(tail, again)


def _exact_jacobians(x, u, p):
    z = ca.vertcat(MODEL.ode, MODEL.y)
    xu = ca.vertcat(MODEL.x, MODEL.u)
    jac = ca.Function("j", [MODEL.x, MODEL.u, MODEL.p], [ca.jacobian(z, xu)])
    return np.array(jac(x, u, p))


@pytest.mark.parametrize("fmi_version", VERSIONS)
def test_directional_derivatives(build_robot3r_fmu, fmi_version):
    rng = np.random.default_rng(0)
    with fmu_plant(build_robot3r_fmu(fmi_version), parameters={"m_pl": 0.7}) as fp:
        u = torque(0.3)
        run_trial(fp, 0.3)
        fp.step(u, 1e-3)  # leaves u as the current input
        # the current state, read back through the outputs q1..qd3
        y = np.zeros(MODEL.ny)
        fp.read(y)
        x = y[: MODEL.nx]
        p = MODEL.parameter_vector({"m_pl": 0.7})
        unknowns = [f"der({s})" for s in MODEL.state_names] + list(MODEL.output_names)
        knowns = list(MODEL.state_names) + list(MODEL.input_names)
        jac = _exact_jacobians(x, u, p)
        f = MODEL.ode_function()
        h = MODEL.output_function()

        def z(xu):
            return np.concatenate([np.array(f(xu[:6], xu[6:], p)).ravel(),
                                   np.array(h(xu[:6], xu[6:], p)).ravel()])

        xu = np.concatenate([x, u])
        for _ in range(3):
            seed = rng.standard_normal(len(knowns))
            dd = fp.directional_derivative(unknowns, knowns, seed)
            assert np.max(np.abs(dd - jac @ seed)) <= 1e-10 * (1 + np.max(np.abs(jac @ seed)))
            eps = 1e-6
            fd = (z(xu + eps * seed) - z(xu - eps * seed)) / (2 * eps)
            assert np.max(np.abs(dd - fd)) <= 1e-5 * (1 + np.max(np.abs(fd)))
        # a single entry: d x / d q1 and d der(qd1)/ d tau1
        one = fp.directional_derivative(["x", "der(qd1)"], ["q1", "tau1"], [1.0, 0.0])
        assert np.allclose(one, jac[[MODEL.nx + 6, 3], 0], rtol=1e-12, atol=1e-14)
        with pytest.raises(FmuError, match="neither an input nor a state"):
            fp.directional_derivative(["x"], ["m1"], [1.0])


@pytest.mark.parametrize("fmi_version", VERSIONS)
def test_non_finite_step_says_when(build_robot3r_fmu, fmi_version):
    path = build_robot3r_fmu(fmi_version)
    with fmu_plant(path) as fp:
        run_trial(fp, 0.01)
        with pytest.raises(FmuError) as info:
            for _ in range(1000):
                fp.step(np.array([1e300, -1e300, 1e300]), 1e-3)
    msg = str(info.value)
    assert str(path) in msg and "doStep" in msg and "t = 0.01" in msg
    assert "Error" in msg and "non-finite" in msg


@pytest.mark.parametrize("fmi_version", VERSIONS)
def test_bad_value_references_are_errors(build_robot3r_fmu, fmi_version):
    with fmu_plant(build_robot3r_fmu(fmi_version)) as fp:
        fmu = fp._fmu
        get = fmu.getReal if fmi_version == 2 else fmu.getFloat64
        set_ = fmu.setReal if fmi_version == 2 else fmu.setFloat64
        with pytest.raises(Exception, match="status 3"):
            get([10_000])
        with pytest.raises(Exception, match="status 3"):
            set_([MODEL.np + 1 + MODEL.nx + MODEL.nu], [1.0])  # an output
        with pytest.raises(Exception, match="status 3"):
            set_([1 + MODEL.np], [1.0])  # a start value after initialisation
        assert "not a settable Real" in " ".join(fp._log)


def test_unsupported_functions_return_error(build_robot3r_fmu):
    with fmu_plant(build_robot3r_fmu(2)) as fp:
        with pytest.raises(Exception, match="status 3"):
            fp._fmu.cancelStep()
        assert any("not supported" in m for m in fp._log)


@pytest.mark.parametrize("fmi_version", VERSIONS)
def test_hot_path_allocates_nothing(build_robot3r_fmu, fmi_version):
    import tracemalloc

    with fmu_plant(build_robot3r_fmu(fmi_version)) as fp:
        u, y = np.array([1.0, 2.0, 3.0]), np.zeros(MODEL.ny)
        for _ in range(100):  # warm up
            fp.step(u, 1e-3)
            fp.read(y)
        tracemalloc.start()
        before = tracemalloc.take_snapshot()
        for _ in range(2000):
            fp.step(u, 1e-3)
            fp.read(y)
        after = tracemalloc.take_snapshot()
        tracemalloc.stop()
    grown = sum(s.size_diff for s in after.compare_to(before, "filename"))
    assert grown < 2000  # bytes, independent of the number of steps


def test_serialized_state_round_trip(build_robot3r_fmu):
    with fmu_plant(build_robot3r_fmu(2)) as fp:
        run_trial(fp, 0.2)
        state = fp.get_state()
        blob = fp._fmu.serializeFMUstate(state.pointer)
        tail = run_trial(fp, 0.2)
        restored = fp._fmu.deSerializeFMUstate(blob)
        fp._fmu.setFMUstate(restored)
        fp._fmu.freeFMUstate(restored)
        fp.t = state.time
        assert np.array_equal(run_trial(fp, 0.2), tail)


def test_reset_falls_back_to_reinstantiation(build_robot3r_fmu, monkeypatch):
    with fmu_plant(build_robot3r_fmu(2), parameters={"m_pl": 0.5}) as fp:
        first = run_trial(fp, 0.5)

        def broken_reset() -> None:
            raise RuntimeError("fmi2Reset failed with status 3 (error).")

        calls = []
        instantiate = fp._instantiate
        monkeypatch.setattr(fp._fmu, "reset", broken_reset)
        monkeypatch.setattr(fp, "_instantiate", lambda: (calls.append(1), instantiate()))
        fp.reset()
        assert calls == [1]
        assert np.array_equal(run_trial(fp, 0.5), first)
