"""Open an SSP system of FMUs as the plant of an experiment (``[plant] ssp = ...``)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from ilc_cosim.config import PlantConfig
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.plants.system_plant import SystemPlant

__all__ = ["open_system", "resolve_ssp"]


def resolve_ssp(ssp: str | Path) -> Path:
    """The SSP file of ``plant.ssp``: the file itself, or, when it does not exist and is
    named after a built-in system (``arm_with_drives.ssp``), that system built on demand
    into the FMU cache (:func:`ilc_cosim.export.systems.ensure_system`)."""
    from ilc_cosim.export.systems import BUILTIN_SYSTEMS, ensure_system

    path = Path(ssp)
    if not path.exists() and path.suffix == ".ssp" and path.stem in BUILTIN_SYSTEMS:
        return ensure_system(path.stem)
    return path


def open_system(cfg: PlantConfig, start: Mapping[str, float]) -> tuple[SystemPlant, dict]:
    """The :class:`SystemPlant` of ``cfg`` and its description for ``run.json``.

    Raises
    ------
    ConfigError
        For scales (not supported on a system) or any error of the system itself.
    """
    if cfg.scales:
        raise ConfigError(f"plant.scales: not supported for a system (ssp = {cfg.ssp!r}); "
                          "scale inside the system instead")
    plant = SystemPlant(resolve_ssp(cfg.ssp), inputs=cfg.inputs, outputs=cfg.output_order,
                        velocity_of=dict(zip(cfg.outputs, cfg.velocities, strict=False)),
                        parameters=cfg.parameters, start_values=start, master=cfg.master)
    info = plant.info()
    info["units"] = plant.units()
    return plant, info
