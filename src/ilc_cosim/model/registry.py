"""Built-in plant models, looked up by name."""

from __future__ import annotations

import importlib
import importlib.util
from functools import cache
from pathlib import Path

from ilc_cosim.exceptions import ConfigError
from ilc_cosim.model.plant_model import PlantModel

__all__ = ["builtin_model_names", "load_builtin_model", "builtin_model_source"]

_BUILTIN = {"robot3r": "casadi_models.robot3r", "dc_drive": "casadi_models.dc_drive",
            "encoder": "casadi_models.encoder"}


def builtin_model_names() -> tuple[str, ...]:
    """Names accepted by :func:`load_builtin_model`."""
    return tuple(_BUILTIN)


@cache
def load_builtin_model(name: str) -> PlantModel:
    """Build the built-in model ``name`` (cached; models are immutable).

    Raises
    ------
    ConfigError
        If ``name`` is not a built-in model.
    """
    key = name.lower()
    if key not in _BUILTIN:
        raise ConfigError(
            f"unknown built-in model {name!r}; expected one of: {', '.join(_BUILTIN)}"
        )
    module = importlib.import_module(_BUILTIN[key])
    return module.build_model()


def builtin_model_source(name: str) -> Path | None:
    """The source file that defines the built-in model ``name`` (found without running
    it), or None if it cannot be located."""
    module = _BUILTIN.get(name.lower())
    spec = importlib.util.find_spec(module) if module else None
    return Path(spec.origin) if spec is not None and spec.origin else None
