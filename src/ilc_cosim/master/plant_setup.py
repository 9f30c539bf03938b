"""Open the plant an experiment asks for: the built-in model (as FMU or CasADi) or any FMU."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from ilc_cosim.config import PlantConfig
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.plants.casadi_plant import CasadiPlant
from ilc_cosim.plants.protocol import Plant

__all__ = ["PlantHandle", "open_plant", "start_values", "check_parameters"]


@dataclass
class PlantHandle:
    """An open plant and a description of what it is (for run.json and reports)."""

    plant: Plant
    info: dict = field(default_factory=dict)


def start_values(
    cfg: PlantConfig,
    r0: np.ndarray | None,
    rd0: np.ndarray | None,
    velocity_of: Mapping[str, str] | None = None,
) -> dict[str, float]:
    """Start values by *state* name (built-in model) or variable name (FMU).

    With ``align_start`` the tracked outputs and their rates start on the reference
    ``r0``, ``rd0`` at t = 0. For the built-in model the rates are aligned through the
    model's ``velocity_of`` even when no velocity outputs are mapped.
    """
    values = dict(cfg.start)
    if not cfg.align_start:
        return values
    if r0 is None or rd0 is None:
        raise ConfigError("plant.align_start needs the reference at t = 0")
    if cfg.model is None:  # a third-party FMU or a system: start variables by name
        names = cfg.start_variables
        given = list(r0) + (list(rd0) if cfg.velocities else [])
    else:
        rates = tuple(cfg.velocities) or tuple(
            (velocity_of or {}).get(o, "") for o in cfg.outputs)
        if not all(rates):
            raise ConfigError(
                "plant.align_start: the model has no rate state for every tracked output "
                f"({', '.join(cfg.outputs)}); map plant.velocities or start the plant by hand"
            )
        names = tuple(cfg.outputs) + rates
        given = list(r0) + list(rd0)
    values.update({n: float(v) for n, v in zip(names, given, strict=False)})
    return values


def check_parameters(cfg: PlantConfig, model: object = None) -> None:
    """Check the parameter values of ``cfg`` against the built-in model's declared ranges
    (:class:`~ilc_cosim.model.Variable` ``minimum``; finite values), whatever the backend.

    A third-party FMU's values are checked against the ``min`` / ``max`` its
    ``modelDescription.xml`` declares when it is opened (:class:`~ilc_cosim.plants.FmuPlant`);
    here only that they are finite.

    Raises
    ------
    ConfigError
        Naming the parameter, the range expected and the value.
    """
    if cfg.model is None:
        # values may be lists (FMI 3 array parameters, set whole)
        bad = {k: v for k, v in cfg.parameters.items()
               if not np.all(np.isfinite(np.asarray(v, dtype=float)))}
        if bad:
            name, value = next(iter(bad.items()))
            raise ConfigError(f"plant.parameters.{name}: expected a finite number, got {value}")
        return
    if model is None:
        from ilc_cosim.model import load_builtin_model

        model = load_builtin_model(cfg.model)
    model.parameter_vector(cfg.parameters)  # raises a ConfigError naming the parameter


@contextmanager
def open_plant(
    cfg: PlantConfig, *, r0: np.ndarray | None = None, rd0: np.ndarray | None = None
) -> Iterator[PlantHandle]:
    """Open the plant of ``cfg`` with its outputs in ``cfg.output_order``; close it after.

    With ``cfg.isolated`` the FMU runs in a worker process
    (:class:`~ilc_cosim.master.isolated.IsolatedFmuPlant`, ``cfg.timeout`` s per trial).
    """
    from ilc_cosim.model import load_builtin_model

    if cfg.ssp is not None:  # a system of FMUs (SSP)
        from ilc_cosim.master.system_setup import open_system

        check_parameters(cfg)
        plant, info = open_system(cfg, start_values(cfg, r0, rd0))
        try:
            yield PlantHandle(plant, info)
        finally:
            plant.close()
        return
    builtin = cfg.fmu is None
    # the symbolic model is built only when needed: to simulate it, to check start values
    # against its states, or parameter values against its declared ranges (the FMU alone
    # knows its variables and units)
    need_model = builtin and (cfg.backend == "casadi" or bool(cfg.start) or cfg.align_start
                              or bool(cfg.parameters))
    model = load_builtin_model(cfg.model) if need_model else None
    check_parameters(cfg, model)
    start = start_values(cfg, r0, rd0, model.velocity_of if model is not None else None)
    if model is not None:
        unknown = [s for s in start if s not in model.state_names]
        if unknown:
            raise ConfigError(
                f"plant.start: {unknown[0]!r} is not a state of model {model.name!r} "
                f"(states: {', '.join(model.state_names)})"
            )
    velocity_of = dict(zip(cfg.outputs, cfg.velocities, strict=False))
    if model is not None and cfg.backend == "casadi":
        plant = CasadiPlant(
            model, parameters=cfg.parameters, initial_state=start,
            n_substeps=cfg.n_substeps, inputs=cfg.inputs, outputs=cfg.output_order,
        )
        info = {"kind": "casadi", "model": model.name, "n_substeps": cfg.n_substeps}
    else:
        from ilc_cosim.export import ensure_fmu
        from ilc_cosim.plants import FmuPlant

        if builtin:
            path = ensure_fmu(cfg.model, fmi_version=cfg.fmi_version, n_substeps=cfg.n_substeps)
            start = {f"{k}_0": v for k, v in start.items()}
        else:
            path = cfg.fmu
        kwargs = dict(inputs=cfg.inputs, outputs=cfg.output_order, velocity_of=velocity_of,
                      parameters=cfg.parameters, start_values=start, scales=cfg.scales,
                      interface=cfg.interface, solver=cfg.solver, rtol=cfg.rtol,
                      n_substeps=cfg.n_substeps)
        if cfg.isolated:
            from ilc_cosim.master.isolated import IsolatedFmuPlant

            plant = IsolatedFmuPlant(path, timeout=cfg.timeout,
                                     memory_limit_mb=cfg.memory_limit_mb, **kwargs)
        else:
            plant = FmuPlant(path, **kwargs)
        info = {
            "kind": "fmu", "model": plant.model_name, "fmu": str(path),
            "fmi_version": plant.fmi_version, "sha256": plant.checksum,
            "n_substeps": cfg.n_substeps if cfg.fmu is None else None,
            "interface": getattr(plant, "interface", "co_simulation"),
        }
        if info["interface"] == "model_exchange":
            info.update(solver=cfg.solver, n_substeps=cfg.n_substeps, rtol=cfg.rtol)
        if cfg.scales:
            info["scales"] = dict(cfg.scales)
        if cfg.isolated:
            info.update(isolated=True, timeout=cfg.timeout, memory_limit_mb=cfg.memory_limit_mb)
    info["units"] = _units(cfg, model, plant)
    try:
        yield PlantHandle(plant, info)
    finally:
        plant.close()


def _units(cfg: PlantConfig, model, plant) -> dict[str, str]:
    """Units of the mapped inputs and outputs (``""`` when unknown), for labels."""
    found: dict[str, str] = {}
    if model is not None:
        for v in (*model.states, *model.inputs, *model.outputs):
            found[v.name] = v.unit
    md = getattr(plant, "model_description", None)
    for v in getattr(md, "modelVariables", ()) or ():
        unit = getattr(v, "unit", None) or getattr(getattr(v, "declaredType", None), "unit",
                                                    None)
        found.setdefault(v.name, unit or "")
    return {n: found.get(n, "") for n in (*cfg.inputs, *cfg.output_order)}
