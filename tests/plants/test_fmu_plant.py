"""FmuPlant with a hand-written third-party FMU, and FmuPlant's error reporting."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from ilc_cosim.exceptions import FmuError
from ilc_cosim.plants import FmuPlant
from ilc_cosim.plants.protocol import Plant

M, C, K = 2.0, 0.5, 8.0


def force(t: float) -> float:
    return 3.0 * np.sin(2.0 * t) + 1.0


def mass_spring_rk4(x0: float, m: float, n: int, dt: float, nsub: int = 10) -> np.ndarray:
    """Independent numpy implementation of the FMU's scheme: nsub RK4 substeps per step."""
    def f(s, F):
        return np.array([s[1], (F - C * s[1] - K * s[0]) / m])

    s = np.array([x0, 0.0])
    out = [s.copy()]
    h = dt / nsub
    for k in range(n):
        F = force(k * dt)
        for _ in range(nsub):
            k1 = f(s, F)
            k2 = f(s + h / 2 * k1, F)
            k3 = f(s + h / 2 * k2, F)
            k4 = f(s + h * k3, F)
            s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(s.copy())
    return np.array(out)


def mass_spring_exact(x0: float, m: float, n: int, dt: float) -> np.ndarray:
    """Exact zero-order-hold solution (matrix exponential of the augmented system)."""
    a = np.array([[0.0, 1.0, 0.0], [-K / m, -C / m, 1.0 / m], [0.0, 0.0, 0.0]])
    phi = expm(a * dt)
    s = np.array([x0, 0.0])
    out = [s.copy()]
    for k in range(n):
        s = phi[:2, :2] @ s + phi[:2, 2] * force(k * dt)
        out.append(s.copy())
    return np.array(out)


def run(plant: FmuPlant, n: int, dt: float) -> np.ndarray:
    y = np.zeros((n + 1, 2))
    u = np.zeros(1)
    for k in range(n):
        plant.read(y[k])
        u[0] = force(k * dt)
        plant.step(u, dt)
    plant.read(y[n])
    return y


def test_thirdparty_fmu_matches_independent_solutions(thirdparty_fmus):
    n, dt = 3000, 1e-3
    with FmuPlant(thirdparty_fmus["ok"], inputs=["F"], outputs=["pos", "vel"],
                  velocity_of={"pos": "vel"}, parameters={"m": M}) as fp:
        assert isinstance(fp, Plant)
        assert fp.model_name == "MassSpring" and fp.fmi_version == 2
        assert fp.input_names == ("F",) and fp.output_names == ("pos", "vel")
        assert fp.velocity_of == {"pos": "vel"}
        assert len(fp.checksum) == 64
        y = run(fp, n, dt)
        # reset re-applies parameters and start values
        fp.reset()
        assert np.array_equal(run(fp, n, dt), y)
    assert np.max(np.abs(y - mass_spring_rk4(0.1, M, n, dt))) <= 1e-12
    assert np.max(np.abs(y - mass_spring_exact(0.1, M, n, dt))) <= 1e-9
    assert np.ptp(y[:, 0]) > 0.1


def test_thirdparty_parameters_and_start_values(thirdparty_fmus):
    n, dt = 500, 2e-3
    with FmuPlant(thirdparty_fmus["ok"], inputs=["F"], outputs=["pos", "vel"],
                  parameters={"m": 3.0}, start_values={"pos0": -0.2}) as fp:
        y = run(fp, n, dt)
    assert np.max(np.abs(y - mass_spring_exact(-0.2, 3.0, n, dt))) <= 1e-9


def test_thirdparty_failing_step_says_when(thirdparty_fmus):
    path = thirdparty_fmus["ok"]
    with FmuPlant(path, inputs=["F"], outputs=["pos"], parameters={"fail_at": 0.05}) as fp:
        with pytest.raises(FmuError) as info:
            run(fp, 100, 1e-3)
    msg = str(info.value)
    assert str(path) in msg
    assert "doStep from t = 0.04" in msg and "status 3 (Error)" in msg
    assert "configured to fail" in msg  # the FMU's own log message is included


def test_thirdparty_without_state_support(thirdparty_fmus):
    with FmuPlant(thirdparty_fmus["ok"], inputs=["F"], outputs=["pos"]) as fp:
        with pytest.raises(FmuError, match="canGetAndSetFMUstate"):
            fp.get_state()
        with pytest.raises(FmuError, match="providesDirectionalDerivative"):
            fp.directional_derivative(["pos"], ["F"], [1.0])


def test_close_is_idempotent_and_removes_files(thirdparty_fmus):
    fp = FmuPlant(thirdparty_fmus["ok"], inputs=["F"], outputs=["pos"])
    unzip = fp._unzip_dir
    assert unzip is not None and unzip.is_dir()
    fp.close()
    fp.close()
    assert not unzip.exists()
    with pytest.raises(FmuError, match="closed"):
        fp.reset()


@pytest.mark.parametrize(
    ("variant", "match"),
    [
        ("not_zip", "not a zip archive"),
        ("no_md", "no modelDescription.xml"),
        ("fmi1", "FMI 1.0 FMUs are not supported"),
        # accepted as model exchange now; this library refuses fmi2ModelExchange itself
        ("me_only", "instantiation failed"),
    ],
)
def test_unsuitable_files(thirdparty_fmus, variant, match):
    path = thirdparty_fmus[variant]
    with pytest.raises(FmuError, match=match) as info:
        FmuPlant(path, inputs=["F"], outputs=["pos"])
    assert str(path) in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(FmuError, match="no such FMU file"):
        FmuPlant(tmp_path / "nope.fmu", inputs=[], outputs=[])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"inputs": ["f"], "outputs": ["pos"]}, r"no variable named 'f'.*close matches: F"),
        ({"inputs": ["F"], "outputs": ["poss"]}, r"no variable named 'poss'.*close matches: pos"),
        ({"inputs": ["F"], "outputs": ["m"]}, "output 'm' has causality 'parameter'"),
        ({"inputs": ["F"], "outputs": ["F"]}, "output 'F' has causality 'input'"),
        ({"inputs": ["pos"], "outputs": ["vel"]}, "'pos' is not an input"),
        ({"inputs": ["F"], "outputs": ["pos"], "parameters": {"mass": 1.0}},
         r"no variable named 'mass'"),
        ({"inputs": ["F"], "outputs": ["pos"], "velocity_of": {"pos": "vel"}},
         "'vel', which is not among the outputs"),
    ],
)
def test_bad_names(thirdparty_fmus, kwargs, match):
    path = thirdparty_fmus["ok"]
    with pytest.raises(FmuError, match=match) as info:
        FmuPlant(path, **kwargs)
    assert str(path) in str(info.value)
