"""Built-in plant models, looked up by name."""

from __future__ import annotations

import importlib
from functools import cache

from ilc_cosim.exceptions import ConfigError
from ilc_cosim.model.plant_model import PlantModel

__all__ = ["builtin_model_names", "load_builtin_model"]

_BUILTIN = {"robot3r": "casadi_models.robot3r"}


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
