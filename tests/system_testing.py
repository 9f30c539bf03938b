"""Tiny CasADi models and SSP systems for the system-plant tests."""

from __future__ import annotations

from pathlib import Path

import casadi as ca

from ilc_cosim.export import export_fmu
from ilc_cosim.export.ssp_writer import ComponentSpec, ConnectionSpec, ConnectorSpec, write_ssp
from ilc_cosim.model import PlantModel, Variable


def lag_model(name: str = "Lag", unit_in: str = "V", unit_out: str = "V") -> PlantModel:
    """First-order lag ``T dx/dt = k u - x``, ``y = x`` (no direct feedthrough)."""
    x, u, p = ca.SX.sym("x", 1), ca.SX.sym("u", 1), ca.SX.sym("p", 2)
    return PlantModel(
        name=name,
        states=(Variable("x", unit_out, "state", 0.0),),
        inputs=(Variable("u", unit_in, "input"),),
        outputs=(Variable("y", unit_out, "output"),),
        parameters=(Variable("T", "s", "time constant", 0.1, 0.0, True),
                    Variable("k", "1", "gain", 1.0)),
        x=x, u=u, p=p, ode=(p[1] * u - x) / p[0], y=x,
    )


def gain_model(name: str = "Gain", unit: str = "V") -> PlantModel:
    """``y = k u`` (direct feedthrough); a dummy state at rest."""
    x, u, p = ca.SX.sym("x", 1), ca.SX.sym("u", 1), ca.SX.sym("p", 1)
    return PlantModel(
        name=name,
        states=(Variable("s", "", "unused state", 0.0),),
        inputs=(Variable("u", unit, "input"),),
        outputs=(Variable("y", unit, "output"),),
        parameters=(Variable("k", "1", "gain", 2.0),),
        x=x, u=u, p=p, ode=ca.SX(0), y=p[0] * u,
    )


def build_fmus(root: Path) -> dict[str, Path]:
    """The lag, the gain and a lag whose input is in A (for the unit checks)."""
    return {
        "lag": export_fmu(lag_model(), root / "Lag.fmu", declare_dependencies=True),
        "gain": export_fmu(gain_model(), root / "Gain.fmu", declare_dependencies=True),
        "lag_amp": export_fmu(lag_model("LagAmp", "A", "A"), root / "LagAmp.fmu",
                              declare_dependencies=True),
    }


def chain_ssp(fmus: dict[str, Path], path: Path, *, parameters=None, parameter_files=False,
              extra=()) -> Path:
    """System input ``u`` -> lag -> gain -> system output ``y``."""
    params = parameters or {"lag": {"T": 0.05, "k": 1.0}, "gain": {"k": 3.0}}
    return write_ssp(
        path, "chain",
        [ComponentSpec("lag", fmus["lag"], params.get("lag", {})),
         ComponentSpec("gain", fmus["gain"], params.get("gain", {}))],
        [ConnectionSpec("u", "lag.u"), ConnectionSpec("lag.y", "gain.u"),
         ConnectionSpec("gain.y", "y"), *extra],
        [ConnectorSpec("u", "input", "Real", "V"), ConnectorSpec("y", "output", "Real", "V")],
        parameter_files=parameter_files,
    )


def run_native(plant, u, dt: float):
    """Outputs ``(N + 1, n_out)`` of ``plant`` stepped by its compiled master through
    ctypes (what the compiled trial loop calls), from its reset state."""
    import ctypes

    import numpy as np

    iface = plant.native_interface()
    lib = plant._native.lib
    comp = ctypes.c_void_p(iface.component)
    n_out = len(plant.output_names)
    y = np.zeros((len(u) + 1, n_out))
    buf_in = (ctypes.c_double * u.shape[1])()
    buf_out = (ctypes.c_double * n_out)()
    for k in range(len(u) + 1):
        assert lib.ilc_sys_get_real(comp, iface.vr_out, n_out, buf_out) == 0
        y[k] = list(buf_out)
        if k == len(u):
            break
        buf_in[:] = list(u[k])
        assert lib.ilc_sys_set_real(comp, iface.vr_in, u.shape[1], buf_in) == 0
        assert lib.ilc_sys_do_step(comp, k * dt, dt, 1) == 0
    return y


def run_python(plant, u, dt: float):
    """Outputs ``(N + 1, n_out)`` of ``plant`` stepped by :meth:`step` (Python master)."""
    import numpy as np

    y = np.zeros((len(u) + 1, len(plant.output_names)))
    for k in range(len(u)):
        plant.read(y[k])
        plant.step(u[k], dt)
    plant.read(y[-1])
    return y
