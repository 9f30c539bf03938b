"""Parameters and start values of an FMU by name: scalars, FMI 3 array elements and whole
arrays (row-major lists), any numeric or Boolean type, structural parameters flagged for
FMI 3 Configuration Mode. Not the hot path: set through fmpy's typed setters."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ilc_cosim.exceptions import FmuError
from ilc_cosim.plants.fmu_variables import (
    _CTYPES,
    _FMI2_FUNC,
    _INTEGER,
    _lookup,
    _start_values,
    _type_range,
)

__all__ = ["ParameterValue", "resolve_parameter", "set_parameter"]


@dataclass(frozen=True)
class ParameterValue:
    """A parameter or start value ready to be set: variable, FMI type, whole-array values,
    and whether it is a structural parameter (FMI 3 Configuration Mode)."""

    name: str
    variable: Any
    values: tuple[float | int | bool, ...]
    structural: bool


def resolve_parameter(name: str, value: Any, variables: Mapping[str, Any],
                      parameters: Mapping[str, Any], kind: str,
                      path: Path | str) -> ParameterValue:
    """Check ``value`` for the variable ``name`` (scalar, element or whole array) and
    convert it to the variable's type.

    Raises
    ------
    FmuError
        For an unknown name, an unsupported type (String, Binary, Clock), a list of the
        wrong length, a non-integral or out-of-range integer, naming file and variable.
    """
    var, shape, flat = _lookup(name, variables, parameters, kind, path)
    t = var.type
    if t not in _CTYPES:
        raise FmuError(f"{path}: {kind} {name!r} has type {t}; expected a number or Boolean "
                       "variable (Float64/32, Int8..UInt64, Boolean; FMI 2 Real, Integer, "
                       "Boolean)")
    size = math.prod(shape) if shape else 1
    given = list(value) if isinstance(value, (list, tuple)) else [value]
    if flat is not None or not shape:
        if len(given) != 1:
            raise FmuError(f"{path}: {kind} {name!r} is a scalar; expected one number, got "
                           f"{len(given)}")
    elif len(given) != size:
        raise FmuError(f"{path}: {kind} {name!r} has shape {shape} ({size} values, row-major); "
                       f"got {len(given)} values")
    if flat is not None:
        full = list(_start_values(var, size))
        full[flat] = given[0]
        given = full
    converted = tuple(_convert(v, t, f"{path}: {kind} {name!r}") for v in given)
    return ParameterValue(name, var, converted, var.causality == "structuralParameter")


def _convert(v: Any, t: str, where: str) -> float | int | bool:
    if isinstance(v, bool):
        v = float(v)
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise FmuError(f"{where}: expected a number, got {v!r}") from None
    if t == "Boolean":
        if x not in (0.0, 1.0):
            raise FmuError(f"{where}: expected 0 or 1 (false/true) for a Boolean, got {v!r}")
        return bool(x)
    if not math.isfinite(x) and t in _INTEGER:
        raise FmuError(f"{where}: expected a finite integer, got {v!r}")
    if t in _INTEGER:
        lo, hi = _type_range(t)
        if not x.is_integer() or not lo <= x <= hi:
            raise FmuError(f"{where}: expected an integer in [{lo}, {hi}] for type {t}, "
                           f"got {v!r}")
        return int(x)
    return x


def set_parameter(fmu: Any, fmi_version: int, p: ParameterValue) -> None:
    """Set ``p`` through fmpy's typed setters (not the hot path)."""
    t = p.variable.type
    func = (_FMI2_FUNC[t] if fmi_version == 2 else t)
    setter = getattr(fmu, f"set{func}")
    values = list(p.values)
    if fmi_version == 2 and t == "Boolean":
        values = [int(v) for v in values]
    setter([p.variable.valueReference], values)
