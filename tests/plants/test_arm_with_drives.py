"""The built-in 7-FMU system (arm + 3 drives + 3 encoders): built from the CasADi models,
stepped by the compiled master as by the Python one, checked against libcosim, learned
through the master as any plant."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from system_testing import run_native, run_python

from ilc_cosim.config import builtin_experiment, parse_experiment
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.export.systems import ensure_system
from ilc_cosim.master.experiment import run_experiment
from ilc_cosim.plants.system_plant import SystemPlant

INPUTS = ["drive1.u", "drive2.u", "drive3.u"]
OUTPUTS = ["arm.q1", "arm.q2", "arm.q3", "enc1.q_meas", "enc2.qd_est", "drive3.tau"]
DT = 1e-3


@pytest.fixture(scope="module")
def system(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return ensure_system(out_dir=tmp_path_factory.mktemp("fmus"))


def _voltages(n: int) -> np.ndarray:
    t = np.arange(n) * DT
    return np.column_stack([14 + 3 * np.sin(2 * t), 6 * np.cos(3 * t), 1.5 + np.sin(5 * t)])


def test_the_system_is_built_once_and_reused(system: Path) -> None:
    stamp = system.stat().st_mtime_ns
    assert ensure_system(out_dir=system.parent.parent) == system
    assert system.stat().st_mtime_ns == stamp  # nothing it is made from changed


def test_the_system_as_declared(system: Path) -> None:
    with SystemPlant(system, inputs=INPUTS, outputs=OUTPUTS) as plant:
        assert plant.order == ("arm", "drive1", "drive2", "drive3", "enc1", "enc2", "enc3")
        assert plant.supports_native
        assert plant.components["drive2"].get_real(["tau_max"])[0] == 150.0  # SSP binding
        assert plant.units()["drive1.u"] == "V"
        assert plant.units()["enc2.qd_est"] == "rad/s"
        # encoder angles sit on the 2^14-count grid
        y = run_python(plant, _voltages(300), DT)
    step = 2 * math.pi / 2**14
    counts = y[:, 3] / step
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)  # rounding of q/step
    assert np.abs(y[:, 3] - y[:, 0]).max() <= step / 2 + 1e-12  # half a count at most
    assert np.abs(y[:, 5]).max() <= 50.0  # drive 3's torque limit


def test_torque_limit_saturates_the_drive(system: Path) -> None:
    """48 V on drive 3 drives ~100 A at rest; the torque is n kt i = 5 N m/A times the
    current, limited to tau_max = 50 N m, until the back-EMF of the spinning joint brings
    the current below the limit."""
    u = np.zeros((300, 3))
    u[:, 2] = 48.0
    with SystemPlant(system, inputs=INPUTS, outputs=["drive3.tau", "drive3.i"]) as plant:
        y = run_python(plant, u, DT)
    tau, current = y[:, 0], y[:, 1]
    np.testing.assert_allclose(tau, np.clip(5.0 * current, -50.0, 50.0), rtol=1e-15)  # 1 ulp
    assert np.count_nonzero(tau == 50.0) > 10
    assert current.max() > 10.0  # well beyond the limit's 10 A
    assert tau[-1] < 50.0


@pytest.mark.parametrize("master", ["gauss_seidel", "jacobi"])
def test_compiled_master_equals_python_master(system: Path, master: str) -> None:
    u = _voltages(400)
    with SystemPlant(system, inputs=INPUTS, outputs=OUTPUTS, master=master) as plant:
        a = run_python(plant, u, DT)
        plant.reset()
        b = run_native(plant, u, DT)
    assert np.array_equal(a, b)


def test_libcosim_runs_the_same_system_as_the_jacobi_master(system: Path) -> None:
    pytest.importorskip("libcosimpy")
    from ilc_cosim.plants.libcosim_run import run_libcosim

    u = _voltages(1000)
    ref = run_libcosim(system, INPUTS, OUTPUTS[:5], u, DT)
    with SystemPlant(system, inputs=INPUTS, outputs=OUTPUTS[:5], master="jacobi") as plant:
        y = run_native(plant, u, DT)
    # libcosim passes t and h converted from integer nanoseconds: last-bit differences of
    # h, grown over 1000 steps of the arm; 1e-12 rad leaves 100x room (measured 1e-15)
    np.testing.assert_allclose(y[1:, :3], ref[1:, :3], rtol=0, atol=1e-12)
    assert np.array_equal(y[1:, 3], ref[1:, 3])  # the quantised angle is identical


def test_arm_drives_experiment_parses_and_maps_the_system() -> None:
    cfg = builtin_experiment("arm-drives")
    assert cfg.plant.ssp.endswith("arm_with_drives.ssp") and cfg.plant.model is None
    assert cfg.plant.inputs == tuple(INPUTS)
    assert cfg.plant.master == "gauss_seidel"
    assert not cfg.plant.isolated


def test_the_master_learns_through_the_system(system: Path) -> None:
    """Three trials of the arm-drives experiment (1 s) through the compiled system:
    the error decreases as for any plant, and run.json-style info names the system."""
    cfg = builtin_experiment("arm-drives")
    short = dataclasses.replace(
        cfg, iterations=3, trial=dataclasses.replace(cfg.trial, duration=1.0),
        plant=dataclasses.replace(cfg.plant, ssp=str(system)))
    law = run_experiment(short, quiet=True).law("ilc")
    errs = [max(m.max_abs_error[s] for s in ("arm.q1", "arm.q2", "arm.q3"))
            for m in law.metrics]
    assert errs[2] < errs[1] < errs[0]


def test_plant_config_keeps_ssp_exclusive() -> None:
    base = {"trial": {"duration": 1.0, "step": 0.01},
            "reference": {"signals": {"a.y": "0"}},
            "laws": [{"type": "pd", "kp": [1.0], "kd": [0.0]}]}
    plant = {"ssp": "x.ssp", "inputs": ["a.u"], "outputs": ["a.y"]}
    cfg = parse_experiment({**base, "plant": plant}, "<dict>")
    assert cfg.plant.ssp == "x.ssp" and cfg.plant.model is None
    with pytest.raises(ConfigError, match="exactly one of 'model', 'fmu' or 'ssp'"):
        parse_experiment({**base, "plant": {**plant, "model": "robot3r"}}, "<dict>")
    with pytest.raises(ConfigError, match="isolation is for a single FMU"):
        parse_experiment({**base, "plant": {**plant, "isolated": True}}, "<dict>")
    with pytest.raises(ConfigError, match="plant.master: expected"):
        parse_experiment({**base, "plant": {**plant, "master": "newton"}}, "<dict>")
    with pytest.raises(ConfigError, match=r"plant\.inputs: required"):
        parse_experiment({**base, "plant": {"ssp": "x.ssp", "outputs": ["a.y"]}}, "<dict>")


def test_experiment_toml_writes_the_system_plant_back() -> None:
    """The writer quotes dotted names (``"arm.m_pl"``) and keeps ``ssp`` and ``master``."""
    import tomllib

    from ilc_cosim.config_writer import experiment_toml

    cfg = builtin_experiment("arm-drives")
    text = experiment_toml(cfg)
    assert '"drive1.i_0" = 26.870358' in text
    back = parse_experiment(tomllib.loads(text), cfg.source)
    assert back.plant == cfg.plant
    assert back.laws == cfg.laws
