"""Systems of FMUs: SSP parsing, the Gauss-Seidel / Jacobi master against closed forms,
the compiled master against the Python one, algebraic loops and refused systems."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest
from system_testing import build_fmus, chain_ssp, run_native, run_python

from ilc_cosim.exceptions import ConfigError, FmuError
from ilc_cosim.export.ssp_writer import (
    ComponentSpec,
    ConnectionSpec,
    ConnectorSpec,
    ssd_text,
    write_ssp,
)
from ilc_cosim.plants.ssp import open_ssp
from ilc_cosim.plants.system_plant import SystemPlant

DT = 1e-3
T_LAG, K_LAG, K_GAIN = 0.05, 1.0, 3.0


@pytest.fixture(scope="module")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return build_fmus(tmp_path_factory.mktemp("system_fmus"))


@pytest.fixture(scope="module")
def chain(fmus: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    return chain_ssp(fmus, tmp_path_factory.mktemp("chain") / "chain.ssp")


def _rk4_factor(x: float) -> float:
    """RK4's one-step factor for dx/dt = -x/T at h/T = x (the FMU integrates the lag with
    one RK4 step per communication step)."""
    return 1 - x + x**2 / 2 - x**3 / 6 + x**4 / 24


# -- SSP parsing ----------------------------------------------------------------------

@pytest.mark.parametrize("parameter_files", [False, True])
def test_ssp_parsing_components_connections_and_bindings(
        fmus: dict[str, Path], tmp_path: Path, parameter_files: bool) -> None:
    ssp = chain_ssp(fmus, tmp_path / "c.ssp", parameter_files=parameter_files)
    desc, folder = open_ssp(ssp)
    try:
        assert [c.name for c in desc.components] == ["lag", "gain"]
        assert desc.component("lag").parameters == {"T": 0.05, "k": 1.0}
        assert desc.component("gain").parameters == {"k": 3.0}
        assert desc.component("lag").path.is_file()
        u = desc.component("lag").connector("u")
        assert (u.kind, u.type, u.unit) == ("input", "Real", "V")
        assert [(c.start, c.end) for c in desc.connections] == [
            ("u", "lag.u"), ("lag.y", "gain.u"), ("gain.y", "y")]
        assert [(c.name, c.kind) for c in desc.connectors] == [("u", "input"), ("y", "output")]
        members = zipfile.ZipFile(ssp).namelist()
        assert ("resources/lag.ssv" in members) == parameter_files
    finally:
        import shutil

        shutil.rmtree(folder)
    assert not folder.exists()


def test_written_ssd_is_valid_ssp_1_0_for_fmpy(fmus: dict[str, Path], tmp_path: Path) -> None:
    """fmpy's reader validates the SSD against the SSP 1.0 schema and reads the same."""
    from fmpy.ssp.ssd import read_ssd

    ssd = read_ssd(str(chain_ssp(fmus, tmp_path / "c.ssp")), validate=True)
    names = [e.name for e in ssd.system.elements]
    assert names == ["lag", "gain"]
    conns = [(c.startElement, c.startConnector, c.endElement, c.endConnector)
             for c in ssd.system.connections]
    assert conns == [(None, "u", "lag", "u"), ("lag", "y", "gain", "u"), ("gain", "y", None, "y")]
    values = ssd.system.elements[1].parameterBindings[0].parameterValues[0].parameters
    assert [(p.name, float(p.value)) for p in values] == [("k", 3.0)]


def test_system_level_bindings_and_prefix(fmus: dict[str, Path], tmp_path: Path) -> None:
    text, _ = ssd_text("s", [ComponentSpec("lag", fmus["lag"], {}, ()),
                             ComponentSpec("gain", fmus["gain"], {"k": 5.0}, ())], [])
    binding = ('<ssd:ParameterBindings><ssd:ParameterBinding prefix="sys."><ssd:ParameterValues>'
               '<ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>'
               '<ssv:Parameter name="sys.lag.T"><ssv:Real value="0.5"/></ssv:Parameter>'
               '<ssv:Parameter name="sys.gain.k"><ssv:Real value="7"/></ssv:Parameter>'
               '<ssv:Parameter name="other.x"><ssv:Real value="1"/></ssv:Parameter>'
               '</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>'
               '</ssd:ParameterBinding></ssd:ParameterBindings>')
    text = text.replace("    <ssd:Elements>", binding + "\n    <ssd:Elements>")
    (tmp_path / "resources").mkdir()
    for f in ("lag", "gain"):
        (tmp_path / "resources" / fmus[f].name).write_bytes(fmus[f].read_bytes())
    (tmp_path / "SystemStructure.ssd").write_text(text)
    desc, folder = open_ssp(tmp_path / "SystemStructure.ssd")  # an .ssd beside its FMUs
    assert folder is None
    assert desc.component("lag").parameters == {"T": 0.5}   # from the system binding
    assert desc.component("gain").parameters == {"k": 5.0}  # its own binding wins


# -- the master against closed forms ----------------------------------------------------

def test_gauss_seidel_chain_matches_the_closed_form(chain: Path) -> None:
    """u = 1 -> lag -> gain: lag y_k = K (1 - R^k) (one RK4 step per communication step),
    and Gauss-Seidel hands the gain the lag's output of the same instant: y = k_g y_lag."""
    n = 200
    with SystemPlant(chain, inputs=["u"], outputs=["y", "lag.y"]) as plant:
        assert plant.order == ("lag", "gain")
        y = run_python(plant, np.ones((n, 1)), DT)
    k = np.arange(n + 1)
    lag = K_LAG * (1 - _rk4_factor(DT / T_LAG) ** k)
    # rounding only: R^k by repeated multiplication in the FMU vs powers here, ~k ulp
    np.testing.assert_allclose(y[:, 1], lag, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(y[:, 0], K_GAIN * lag, rtol=1e-13, atol=1e-15)


def test_jacobi_chain_delays_the_gain_by_one_step(chain: Path) -> None:
    n = 200
    with SystemPlant(chain, inputs=["u"], outputs=["y", "lag.y"], master="jacobi") as plant:
        y = run_python(plant, np.ones((n, 1)), DT)
    lag = K_LAG * (1 - _rk4_factor(DT / T_LAG) ** np.arange(n + 1))
    np.testing.assert_allclose(y[:, 1], lag, rtol=1e-13, atol=1e-15)  # as above
    np.testing.assert_allclose(y[1:, 0], K_GAIN * lag[:-1], rtol=1e-13, atol=1e-15)
    assert y[1, 0] == 0.0  # the gain still saw the lag at t = 0


@pytest.mark.parametrize("master", ["gauss_seidel", "jacobi"])
def test_compiled_master_equals_python_master_bit_for_bit(chain: Path, master: str) -> None:
    u = np.sin(np.arange(300) * 0.05)[:, None] + 0.5
    with SystemPlant(chain, inputs=["u"], outputs=["y", "lag.y"], master=master) as plant:
        assert plant.supports_native
        a = run_python(plant, u, DT)
        plant.reset()
        b = run_native(plant, u, DT)
        plant.reset()
        c = run_python(plant, u, DT)  # reset restores t = 0 exactly
    assert np.array_equal(a, b)
    assert np.array_equal(a, c)


def test_feedback_through_a_state_is_no_algebraic_loop(fmus: dict[str, Path],
                                                       tmp_path: Path) -> None:
    """lag.y -> gain.u -> lag.u: a cycle through the lag's state, accepted; with k = -1 the
    lag decays from its start value as (2R - 1)^k."""
    ssp = write_ssp(tmp_path / "fb.ssp", "fb",
                    [ComponentSpec("gain", fmus["gain"], {"k": -1.0}),
                     ComponentSpec("lag", fmus["lag"], {"T": 0.01, "k": 1.0})],
                    [ConnectionSpec("lag.y", "gain.u"), ConnectionSpec("gain.y", "lag.u")])
    with SystemPlant(ssp, inputs=[], outputs=["lag.y"], start_values={"lag.x_0": 1.0}) as plant:
        assert plant.order == ("gain", "lag")  # a cycle: the SSD's first component first
        y = run_python(plant, np.zeros((100, 0)), DT)
        plant.reset()
        assert np.array_equal(run_native(plant, np.zeros((100, 0)), DT), y)
    # the lag steps with u = -y(t) held: y_{k+1} = R y_k - (1 - R) y_k
    r = _rk4_factor(DT / 0.01)
    expect = (2 * r - 1) ** np.arange(101)
    np.testing.assert_allclose(y[:, 0], expect, rtol=1e-12)  # rounding over 100 steps


# -- refused systems ----------------------------------------------------------------------

def test_algebraic_loop_is_refused_with_the_loop_named(fmus: dict[str, Path],
                                                       tmp_path: Path) -> None:
    ssp = write_ssp(tmp_path / "loop.ssp", "loop",
                    [ComponentSpec("a", fmus["gain"]), ComponentSpec("b", fmus["gain"])],
                    [ConnectionSpec("a.y", "b.u"), ConnectionSpec("b.y", "a.u")])
    with pytest.raises(ConfigError, match=r"algebraic loop: .*a\.y -> b\.u.*b\.y -> a\.u") as e:
        SystemPlant(ssp, inputs=[], outputs=["a.y"])
    assert "loop.ssp" in str(e.value)


def test_incompatible_units_are_refused(fmus: dict[str, Path], tmp_path: Path) -> None:
    ssp = write_ssp(tmp_path / "units.ssp", "units",
                    [ComponentSpec("amp", fmus["lag_amp"]), ComponentSpec("gain", fmus["gain"])],
                    [ConnectionSpec("amp.y", "gain.u")])
    with pytest.raises(ConfigError, match=r"units\.ssp.*amp\.y -> gain\.u: incompatible units "
                                          r"\('A' -> 'V'"):
        SystemPlant(ssp, inputs=["amp.u"], outputs=["gain.y"])


def test_incompatible_types_are_refused(fmus: dict[str, Path], tmp_path: Path) -> None:
    conns = (ConnectorSpec("u", "input", "Integer"), ConnectorSpec("y", "output", "Real", "V"))
    ssp = write_ssp(tmp_path / "types.ssp", "types",
                    [ComponentSpec("lag", fmus["lag"]), ComponentSpec("gain", fmus["gain"], {},
                                                                      conns)],
                    [ConnectionSpec("lag.y", "gain.u")])
    with pytest.raises(ConfigError, match=r"types\.ssp: connector gain\.u: the SSD says Integer, "
                                          r"the FMU resources/Gain\.fmu says Real"):
        SystemPlant(ssp, inputs=["lag.u"], outputs=["gain.y"])


def test_dangling_input_is_refused(fmus: dict[str, Path], tmp_path: Path) -> None:
    ssp = write_ssp(tmp_path / "dangle.ssp", "dangle",
                    [ComponentSpec("lag", fmus["lag"]), ComponentSpec("gain", fmus["gain"])],
                    [ConnectionSpec("lag.y", "gain.u")])
    with pytest.raises(ConfigError, match=r"dangle\.ssp: dangling input lag\.u"):
        SystemPlant(ssp, inputs=[], outputs=["gain.y"])
    with SystemPlant(ssp, inputs=["lag.u"], outputs=["gain.y"]) as plant:  # mapped: fine
        assert plant.input_names == ("lag.u",)


def test_missing_component_fmu_is_refused(fmus: dict[str, Path], tmp_path: Path) -> None:
    ssp = chain_ssp(fmus, tmp_path / "c.ssp")
    broken = tmp_path / "missing.ssp"
    with zipfile.ZipFile(ssp) as src, zipfile.ZipFile(broken, "w") as dst:
        for info in src.infolist():
            if not info.filename.endswith("Gain.fmu"):
                dst.writestr(info, src.read(info))
    with pytest.raises(ConfigError, match=r"missing\.ssp: component 'gain': its FMU "
                                          r"'resources/Gain\.fmu' is missing"):
        SystemPlant(broken, inputs=["u"], outputs=["y"])


def test_hostile_ssp_and_hostile_component_are_refused(fmus: dict[str, Path],
                                                       tmp_path: Path) -> None:
    ssp = chain_ssp(fmus, tmp_path / "c.ssp")
    escape = tmp_path / "escape.ssp"
    with zipfile.ZipFile(ssp) as src, zipfile.ZipFile(escape, "w") as dst:
        for info in src.infolist():
            dst.writestr(info, src.read(info))
        dst.writestr("../evil.txt", b"x")
    with pytest.raises(FmuError, match=r"SSP archive refused: .*escape\.ssp.*'\.\.'"):
        SystemPlant(escape, inputs=["u"], outputs=["y"])
    assert not (tmp_path / "evil.txt").exists()
    # a component FMU that is itself hostile: the archive checks apply to every component
    bad_fmu = tmp_path / "Gain.fmu"
    with zipfile.ZipFile(fmus["gain"]) as src, zipfile.ZipFile(bad_fmu, "w") as dst:
        for info in src.infolist():
            dst.writestr(info, src.read(info))
        dst.writestr("/etc/evil", b"x")
    hostile = chain_ssp({**fmus, "gain": bad_fmu}, tmp_path / "hostile.ssp")
    with pytest.raises(FmuError, match=r"Gain\.fmu: archive member '/etc/evil' is an absolute"):
        SystemPlant(hostile, inputs=["u"], outputs=["y"])


def test_ssd_with_a_dtd_and_outside_sources_are_refused(fmus: dict[str, Path],
                                                         tmp_path: Path) -> None:
    text, _ = ssd_text("s", [ComponentSpec("lag", fmus["lag"], {}, ())], [])
    dtd = tmp_path / "dtd" / "SystemStructure.ssd"
    dtd.parent.mkdir()
    dtd.write_text(text.replace("<ssd:System", '<!DOCTYPE x [<!ENTITY a "b">]><ssd:System', 1))
    with pytest.raises(ConfigError, match="DTD"):
        open_ssp(dtd)
    out = tmp_path / "out" / "SystemStructure.ssd"
    out.parent.mkdir()
    out.write_text(text.replace("resources/Lag.fmu", "../Lag.fmu"))
    with pytest.raises(ConfigError, match=r"component 'lag'.*leaves the system's folder"):
        open_ssp(out)


def test_unknown_mapped_names_are_refused(chain: Path) -> None:
    with pytest.raises(ConfigError, match=r"input 'lag\.y' has causality 'output'"):
        SystemPlant(chain, inputs=["lag.y"], outputs=["y"])
    with pytest.raises(ConfigError, match=r"input 'lag\.u' is already fed by a connection"):
        SystemPlant(chain, inputs=["u", "lag.u"], outputs=["y"])
    with pytest.raises(ConfigError, match=r"parameter 'nope\.k'"):
        SystemPlant(chain, inputs=["u"], outputs=["y"], parameters={"nope.k": 1.0})


@pytest.mark.parametrize("master", ["gauss_seidel", "jacobi"])
def test_python_master_hot_path_allocates_nothing(chain: Path, master: str) -> None:
    """Memory does not grow with the steps (the measure of tests/export/test_robot_fmu.py)."""
    import tracemalloc

    with SystemPlant(chain, inputs=["u"], outputs=["y", "lag.y"], master=master) as plant:
        u, y = np.array([1.0]), np.zeros(2)
        for _ in range(100):  # warm up
            plant.step(u, DT)
            plant.read(y)
        tracemalloc.start()
        before = tracemalloc.take_snapshot()
        for _ in range(2000):
            plant.step(u, DT)
            plant.read(y)
        after = tracemalloc.take_snapshot()
        tracemalloc.stop()
    grown = sum(s.size_diff for s in after.compare_to(before, "filename"))
    assert grown < 2000  # bytes, independent of the number of steps
