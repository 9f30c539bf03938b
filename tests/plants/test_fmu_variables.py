"""Variable mapping of third-party FMUs: FMI 3 arrays and structural parameters, Float32,
integer and Boolean I/O with their conversion rules, scales, and the named errors of
wrong mappings (hand-written FMI 3.0 Arrays FMU, FMI 2.0 HardStop and MassSpring)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ilc_cosim.exceptions import DivergenceError, FmuError, FmuWarning
from ilc_cosim.plants import FmuPlant

DT = 0.01


def lag(y: list[float], g: list[list[float]], u: list[float], tau: list[float]) -> list[float]:
    """The FMU's update, written independently in Python floats (libm exp, sums left to
    right as the C loop does): y_i + (1 - exp(-dt / tau_i)) ((G u)_i - y_i)."""
    out = []
    for i, yi in enumerate(y):
        gu = 0.0
        for j, uj in enumerate(u):
            gu += g[i][j] * uj
        out.append(yi + (1.0 - math.exp(-DT / tau[i])) * (gu - yi))
    return out


def test_whole_arrays_and_structural_parameter(arrays_fmus) -> None:
    g = np.array([[1.0, 0.5, 0.0, 0.0], [-0.3, 2.0, 0.0, 1.0], [0, 0, 1, 0], [0, 0, 0, 4]])
    tau = np.array([0.1, 0.2, 0.05, 0.3])
    with FmuPlant(arrays_fmus["ok"], inputs=["u"], outputs=["y"],
                  parameters={"n": 4, "G": g.ravel().tolist(), "tau": tau.tolist()}) as fp:
        # n = 4 set in Configuration Mode: every buffer sized from the declared dimension
        assert fp.input_names == ("u[1]", "u[2]", "u[3]", "u[4]")
        assert fp.output_names == ("y[1]", "y[2]", "y[3]", "y[4]")
        assert not fp.supports_native  # arrays: the Python loop
        u = np.array([[1.0, -2.0, 0.5, 3.0], [0.0, 1.0, 2.0, -1.0]])
        y, out = [0.0] * 4, np.zeros(4)
        for k in range(6):
            fp.step(u[k % 2], DT)
            y = lag(y, g.tolist(), u[k % 2].tolist(), tau.tolist())
        fp.read(out)
    assert out.tolist() == y  # the same double arithmetic: bit for bit


def test_single_elements_keep_the_rest_of_the_array(arrays_fmus) -> None:
    with FmuPlant(arrays_fmus["ok"], inputs=["u[2]"], outputs=["y[2]", "y[1]"],
                  parameters={"tau[2]": 0.2}) as fp:
        assert fp.input_names == ("u[2]",) and fp.output_names == ("y[2]", "y[1]")
        out = np.zeros(2)
        for _ in range(3):
            fp.step(np.array([1.0]), DT)
        fp.read(out)
    assert out[1] == 0.0  # u[1] kept its start value 0, so y[1] stayed exactly 0
    y = [0.0] * 3
    eye = np.eye(3).tolist()
    for _ in range(3):
        y = lag(y, eye, [0.0, 1.0, 0.0], [0.1, 0.2, 0.1])
    assert out[0] == y[1]  # bit for bit


def test_float32_integer_and_boolean_conversion_rules(arrays_fmus) -> None:
    names = ["uf", "ui", "ul", "ub"]
    with FmuPlant(arrays_fmus["ok"], inputs=names, outputs=["yf", "yi", "yl", "yb"]) as fp:
        out = np.zeros(4)
        # ui: round half to even (2.5 -> 2, 3.5 -> 4, -2.5 -> -2), then the integrator
        for ui in (2.5, 3.5, -2.5):
            fp.step(np.array([0.1, ui, ui, 0.49]), DT)
        fp.read(out)
        assert out[1] == 4.0 and out[2] == 4.0  # 2 + 4 - 2, exactly
        assert out[3] == 0.0  # 0.49 < 0.5: false
        yf = np.float32(0.0)
        for _ in range(3):  # the FMU's float32 lag with gain 2 on float32(0.1)
            yf = np.float32(yf + (1.0 - math.exp(-DT / 0.1)) * (2.0 * float(np.float32(0.1)) - yf))
        assert out[0] == float(yf)  # read back exactly as the FMU's float32
        fp.reset()
        fp.step(np.array([0.1, 1e12, 1e12, 0.5]), DT)
        fp.read(out)
        assert out[1] == 2**31 - 1  # clipped to the Int32 range
        assert out[2] == 1e12  # within Int64: exact
        assert out[3] == 1.0  # 0.5 >= 0.5: true
        with pytest.raises(DivergenceError, match="non-finite value for a Int32 variable"):
            fp.step(np.array([0.1, np.nan, 0.0, 0.0]), DT)
        with pytest.raises(DivergenceError, match="beyond the Float32 range"):
            fp.step(np.array([1e39, 0.0, 0.0, 0.0]), DT)


def test_scales_apply_to_inputs_and_outputs(arrays_fmus) -> None:
    with FmuPlant(arrays_fmus["ok"], inputs=["u[1]"], outputs=["y[1]", "yi"],
                  scales={"u[1]": -2.0, "y[1]": 10.0}) as plain:
        assert plain.scales == {"u[1]": -2.0, "y[1]": 10.0, "yi": 1.0}
        out = np.zeros(2)
        plain.step(np.array([1.5]), DT)
        plain.read(out)
    # the FMU sees -3.0 and outputs its lag; the master sees 10 x that
    assert out[0] == 10.0 * lag([0.0], [[1.0]], [-3.0], [0.1])[0]


def test_scaled_input_limits(thirdparty_fmus, tmp_path) -> None:
    import zipfile

    src = thirdparty_fmus["ok"]
    with zipfile.ZipFile(src) as zf:
        files = {n: zf.read(n) for n in zf.namelist()}
    files["modelDescription.xml"] = files["modelDescription.xml"].replace(
        b'<Real start="0" unit="N"/>', b'<Real start="0" unit="N" min="-1" max="4"/>')
    path = tmp_path / "Limited.fmu"
    with zipfile.ZipFile(path, "w") as zf:
        for n, b in files.items():
            zf.writestr(n, b)
    with FmuPlant(path, inputs=["F"], outputs=["pos"], scales={"F": -2.0}) as fp:
        lo, hi = fp.input_limits
    assert lo.tolist() == [-2.0] and hi.tolist() == [0.5]  # F = -2 u in [-1, 4]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"inputs": ["u"], "outputs": ["u"]}, "output 'u\\[1\\]' has causality 'input'|output "
                                              "'u' has causality 'input'"),
        ({"inputs": ["y"], "outputs": ["y"]}, "'y' is not an input \\(causality 'output'\\)"),
        ({"inputs": ["u"], "outputs": ["gf"]}, "output 'gf' has causality 'parameter'"),
        ({"inputs": ["u"], "outputs": ["n"]}, "output 'n' has type UInt64; supported"),
        ({"inputs": ["u"], "outputs": ["y[4]"]},
         "'y\\[4\\]': index \\[4\\] is outside variable 'y' of shape \\(3,\\)"),
        ({"inputs": ["u"], "outputs": ["y", "y[2]"]}, "'y\\[2\\]' is mapped twice"),
        ({"inputs": ["u"], "outputs": ["y"], "parameters": {"n": 2.5}},
         "'n': expected an integer in \\[0, 18446744073709551615\\] for type UInt64"),
        ({"inputs": ["u"], "outputs": ["y"], "parameters": {"G": [1.0, 2.0]}},
         "'G' has shape \\(3, 3\\) \\(9 values, row-major\\); got 2 values"),
        ({"inputs": ["u"], "outputs": ["y"], "scales": {"yf": 2.0}},
         "scale given for 'yf', which is neither a mapped input nor a mapped output"),
    ],
)
def test_wrong_mappings_name_variable_causality_and_file(arrays_fmus, kwargs, match) -> None:
    path = arrays_fmus["ok"]
    with pytest.raises(FmuError, match=match) as info:
        FmuPlant(path, **kwargs)
    assert str(path) in str(info.value)


def test_structural_parameter_outside_configuration_mode_is_the_fmus_error(arrays_fmus):
    """Configuration Mode is what makes ``n`` settable: the FMU itself refuses otherwise."""
    import fmpy
    from fmpy.fmi3 import FMU3Slave

    path = arrays_fmus["ok"]
    md = fmpy.read_model_description(str(path))
    unzip = fmpy.extract(str(path))
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzip,
                    modelIdentifier=md.coSimulation.modelIdentifier)
    fmu.instantiate()
    try:
        with pytest.raises(Exception, match="fmi3SetUInt64"):
            fmu.setUInt64([1], [2])
    finally:
        fmu.freeInstance()


def test_local_output_is_accepted_with_a_warning(hard_stop_fmu) -> None:
    with pytest.warns(FmuWarning, match="output 'der\\(pos\\)' has causality 'local'"):
        with FmuPlant(hard_stop_fmu, inputs=["F"], outputs=["pos", "der(pos)"],
                      solver="rk4") as fp:
            out = np.zeros(2)
            fp.step(np.array([2.0]), 0.5)
            fp.read(out)
    assert out[1] == pytest.approx(1.0, abs=1e-12)  # der(pos) = vel = a t = 2 * 0.5


def test_integer_output_of_an_fmi2_fmu(thirdparty_fmus) -> None:
    with pytest.warns(FmuWarning, match="'counter' has causality 'local'"):
        with FmuPlant(thirdparty_fmus["ok"], inputs=["F"], outputs=["pos", "counter"]) as fp:
            out = np.zeros(2)
            for _ in range(7):
                fp.step(np.zeros(1), 0.01)
            fp.read(out)
    assert out[1] == 7.0  # doSteps taken, read as FMI 2 Integer
