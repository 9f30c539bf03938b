"""Mapping of signal names onto FMU variables: types, arrays, scales, causality.

A *signal* is one real number the master reads or writes per sample. It is an FMU
variable of a supported type: a scalar, one element of an FMI 3 array (``u[2]``,
``A[1,2]``: 1-based, row-major, as in FMI 2's structured naming convention) or a whole
array (``u``), which stands for all its elements in row-major order.

Conversion rules (stated once, applied per sample, without allocation):

* **Float64 / Real**: as is.
* **Float32**: rounded to the nearest float32; a finite value beyond the float32 range is
  refused (it would become infinite).
* **Int32 / Integer / Int64** inputs: rounded half to even (``numpy.rint``) and clipped to
  the type's range; outputs converted exactly (Int64 beyond 2**53 rounds to the nearest
  double).
* **Boolean** inputs: true when ``value >= 0.5``; outputs 0.0 / 1.0.
* A non-finite value for an integer or Boolean input is refused
  (:class:`~ilc_cosim.exceptions.DivergenceError`: the law produced it).

Every signal has a scale ``s`` (default 1): the FMU receives ``s * u`` for an input
signal ``u``; the master sees ``s * y`` for an FMU output ``y``.
"""

from __future__ import annotations

import ctypes
import difflib
import itertools
import math
import re
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ilc_cosim.exceptions import DivergenceError, FmuError, FmuWarning

__all__ = [
    "IO_TYPES",
    "Signal",
    "SignalBus",
    "variable_shape",
    "expand_names",
    "resolve_signals",
    "split_element",
    "variables_of",
]

#: FMI type name -> (ctypes type in FMI 2, ctypes type in FMI 3, numpy dtype)
_CTYPES: dict[str, tuple[Any, Any]] = {
    "Real": (ctypes.c_double, None), "Integer": (ctypes.c_int, None),
    "Boolean": (ctypes.c_int, ctypes.c_bool), "Float64": (None, ctypes.c_double),
    "Float32": (None, ctypes.c_float), "Int8": (None, ctypes.c_int8),
    "UInt8": (None, ctypes.c_uint8), "Int16": (None, ctypes.c_int16),
    "UInt16": (None, ctypes.c_uint16), "Int32": (None, ctypes.c_int32),
    "UInt32": (None, ctypes.c_uint32), "Int64": (None, ctypes.c_int64),
    "UInt64": (None, ctypes.c_uint64),
}
#: Types a mapped input or output may have (FMI 2 and FMI 3 names).
IO_TYPES = ("Real", "Float64", "Float32", "Integer", "Int32", "Int64", "Boolean")
_INTEGER = {"Integer", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64"}
_FMI2_FUNC = {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean"}
_ELEMENT = re.compile(r"^(?P<base>.+)\[(?P<idx>\s*\d+\s*(?:,\s*\d+\s*)*)\]$")
_MAX_ELEMENTS = 1_000_000
_F32_MAX = float(np.finfo(np.float32).max)
_OUTPUT_CAUSALITIES = ("output",)
_WARN_CAUSALITIES = ("local",)


def split_element(name: str) -> tuple[str, tuple[int, ...] | None]:
    """``"A[1,2]"`` -> ``("A", (1, 2))``; a name without an index -> ``(name, None)``."""
    m = _ELEMENT.match(name)
    if m is None:
        return name, None
    return m.group("base"), tuple(int(i) for i in m.group("idx").split(","))


def _type_range(type_name: str) -> tuple[int, int]:
    ctype = _CTYPES[type_name][1] or _CTYPES[type_name][0]
    info = np.iinfo(np.dtype(ctype))
    return int(info.min), int(info.max)


def _float_range(type_name: str) -> tuple[float, float]:
    """The type's range as doubles that convert back without overflow (Int64 max is not a
    double: the largest double below it is used)."""
    lo, hi = _type_range(type_name)
    flo, fhi = float(lo), float(hi)
    return (flo if flo >= lo else float(np.nextafter(flo, 0.0)),
            fhi if fhi <= hi else float(np.nextafter(fhi, 0.0)))


def variable_shape(var: Any, variables: Mapping[str, Any], parameters: Mapping[str, Any],
                   path: Path | str) -> tuple[int, ...]:
    """Declared shape of ``var`` (``()`` for a scalar); a dimension given by a structural
    parameter takes that parameter's value in ``parameters`` if set, else its start."""
    shape = []
    for dim in getattr(var, "dimensions", None) or ():
        if dim.start is not None and dim.start != "":
            size = dim.start
        else:
            ref = dim.variable
            if ref is None:
                raise FmuError(f"{path}: variable {var.name!r}: a dimension refers to value "
                               f"reference {dim.valueReference}, which is no variable")
            size = parameters.get(ref.name, ref.start)
        try:
            n = int(float(size))
        except (TypeError, ValueError):
            raise FmuError(f"{path}: variable {var.name!r}: dimension {size!r} is not an "
                           "integer") from None
        if n < 0:
            raise FmuError(f"{path}: variable {var.name!r}: dimension {n} < 0")
        shape.append(n)
    if shape and math.prod(shape) > _MAX_ELEMENTS:
        raise FmuError(f"{path}: variable {var.name!r} has shape {tuple(shape)}: more than "
                       f"{_MAX_ELEMENTS} elements")
    return tuple(shape)


def _unknown(name: str, variables: Mapping[str, Any], kind: str, path: Path | str) -> FmuError:
    lower: dict[str, list[str]] = {}
    for n in variables:
        lower.setdefault(n.lower(), []).append(n)
    close = [n for key in difflib.get_close_matches(name.lower(), list(lower), n=3)
             for n in lower[key]]
    hint = f"; close matches: {', '.join(close)}" if close else ""
    if len(variables) <= 30:
        hint += f" (variables: {', '.join(variables)})"
    return FmuError(f"{path}: no variable named {name!r} (wanted as {kind}){hint}")


def _lookup(name: str, variables: Mapping[str, Any], parameters: Mapping[str, Any], kind: str,
            path: Path | str) -> tuple[Any, tuple[int, ...], int | None]:
    """``(variable, shape, flat element index or None for the whole variable)``."""
    var = variables.get(name)
    if var is not None:
        return var, variable_shape(var, variables, parameters, path), None
    base, idx = split_element(name)
    var = variables.get(base) if idx is not None else None
    if var is None:
        raise _unknown(name, variables, kind, path)
    shape = variable_shape(var, variables, parameters, path)
    if len(idx) != len(shape) or any(not 1 <= i <= n for i, n in zip(idx, shape, strict=True)):
        raise FmuError(f"{path}: {kind} {name!r}: index {list(idx)} is outside variable "
                       f"{base!r} of shape {shape or '()'} (indices are 1-based)")
    flat = int(np.ravel_multi_index(tuple(i - 1 for i in idx), shape))
    return var, shape, flat


def _element_names(base: str, shape: tuple[int, ...]) -> list[str]:
    ranges = [range(1, n + 1) for n in shape]
    return [f"{base}[{','.join(map(str, ix))}]" for ix in itertools.product(*ranges)]


def expand_names(variables: Mapping[str, Any], names: Sequence[str],
                 parameters: Mapping[str, Any] | None = None,
                 path: Path | str = "FMU") -> tuple[str, ...]:
    """``names`` with every whole-array variable replaced by its element names.

    Names that are no variable are kept (the plant reports them when it is opened).
    """
    out: list[str] = []
    for name in names:
        var = variables.get(name)
        shape = variable_shape(var, variables, parameters or {}, path) if var is not None else ()
        out.extend(_element_names(name, shape) if shape else [name])
    return tuple(out)


@dataclass(frozen=True)
class Signal:
    """One mapped signal: ``name`` (as the master calls it), its FMU ``variable``, the
    variable's ``shape``, the flat ``element`` within it (0 for a scalar) and ``scale``."""

    name: str
    variable: Any
    shape: tuple[int, ...]
    element: int
    scale: float

    @property
    def type(self) -> str:
        return self.variable.type


def resolve_signals(
    names: Sequence[str], variables: Mapping[str, Any], *, direction: str,
    parameters: Mapping[str, Any], scales: Mapping[str, float], path: Path | str,
) -> list[Signal]:
    """The signals of ``names`` (whole arrays expanded), checked for type and causality.

    Parameters
    ----------
    direction : {"input", "output"}
        An input must have causality ``input``; an output ``output`` (``local``
        variables, e.g. continuous states, are accepted with an :class:`FmuWarning`).
    scales : Mapping[str, float]
        Scale per name; a whole array's scale applies to each element.

    Raises
    ------
    FmuError
        Naming the FMU file, the variable, its causality or type, and what was expected.
    """
    signals: list[Signal] = []
    seen: dict[tuple[int, str, int], str] = {}
    for name in names:
        var, shape, flat = _lookup(name, variables, parameters, direction, path)
        if var.type not in IO_TYPES:
            raise FmuError(f"{path}: {direction} {name!r} has type {var.type}; supported for "
                           "inputs and outputs: Float64 (Real), Float32, Int32 (Integer), "
                           "Int64, Boolean")
        causality = var.causality
        if direction == "input" and causality != "input":
            raise FmuError(f"{path}: {name!r} is not an input (causality {causality!r}); an "
                           "input mapping needs a variable with causality 'input'")
        if direction == "output" and causality not in _OUTPUT_CAUSALITIES:
            if causality not in _WARN_CAUSALITIES:
                raise FmuError(f"{path}: output {name!r} has causality {causality!r}; an "
                               "output mapping needs a variable with causality 'output' "
                               "(or 'local', e.g. a continuous state)")
            warnings.warn(f"{path}: output {name!r} has causality 'local', not 'output': its "
                          "value between events is whatever the FMU computed last (read it "
                          "only if you know the FMU updates it)", FmuWarning, stacklevel=4)
        scale = float(scales.get(name, 1.0))
        if not math.isfinite(scale) or scale == 0.0:
            raise FmuError(f"{path}: {direction} {name!r}: scale must be finite and non-zero, "
                           f"got {scale!r}")
        elements = range(math.prod(shape)) if flat is None and shape else [flat or 0]
        element_names = _element_names(name, shape) if flat is None and shape else [name]
        for el, el_name in zip(elements, element_names, strict=True):
            key = (var.valueReference, var.type, el)
            if key in seen:
                raise FmuError(f"{path}: {direction} {el_name!r} is mapped twice (also as "
                               f"{seen[key]!r})")
            seen[key] = el_name
            signals.append(Signal(el_name, var, shape, el, scale))
    return signals


class _Group:
    """The variables of one FMI type on a bus: one C call moves all their values."""

    def __init__(self, type_name: str, fmi_version: int, variables: list[Any],
                 sizes: list[int], dll: Any, setter: bool, stage: np.ndarray) -> None:
        self.type = type_name
        self.fmi3 = fmi_version == 3
        ctype = _CTYPES[type_name][1 if self.fmi3 else 0]
        func = type_name if self.fmi3 else _FMI2_FUNC[type_name]
        prefix = "fmi3" if self.fmi3 else "fmi2"
        self.c_func = getattr(dll, f"{prefix}{'Set' if setter else 'Get'}{func}")
        self.n_vr = len(variables)
        self.vr = (ctypes.c_uint * max(self.n_vr, 1))(*[v.valueReference for v in variables])
        self.n_values = int(sum(sizes))
        self.stage = stage  # float64 view of this group's values in the bus's staging array
        self.native = type_name in ("Real", "Float64")
        if self.native:
            self.buf = stage  # the C function works on the staging array directly
        else:
            self.buf = np.zeros(max(self.n_values, 1), dtype=np.dtype(ctype))[:self.n_values]
        self.ptr = self.buf.ctypes.data_as(ctypes.POINTER(ctype))
        self.integer = type_name in _INTEGER
        self.boolean = type_name == "Boolean"
        if self.integer:
            self.lo, self.hi = _float_range(type_name)
        self.work = np.zeros(self.n_values)
        self.finite = np.zeros(self.n_values, dtype=bool)

    def call(self, comp: Any) -> int:
        if self.fmi3:
            return self.c_func(comp, self.vr, self.n_vr, self.ptr, self.n_values)
        return self.c_func(comp, self.vr, self.n_vr, self.ptr)

    def to_fmu(self, what: str) -> None:
        """Convert the staged float64 values into this group's C buffer."""
        if self.native:
            return
        stage = self.stage
        if self.type == "Float32":
            np.abs(stage, out=self.work)
            np.greater(self.work, _F32_MAX, out=self.finite)  # NaN compares False: passes
            if self.finite.any() and np.isfinite(stage[self.finite]).any():
                raise DivergenceError(f"{what}: a value beyond the Float32 range "
                                      f"({float(np.max(self.work[self.finite])):.6g})")
            np.copyto(self.buf, stage, casting="unsafe")
            return
        np.isfinite(stage, out=self.finite)
        if not self.finite.all():
            raise DivergenceError(f"{what}: a non-finite value for a {self.type} variable "
                                  "(refused: integer and Boolean inputs must be finite)")
        if self.boolean:
            np.greater_equal(stage, 0.5, out=self.finite)
            np.copyto(self.buf, self.finite, casting="unsafe")
        else:
            np.rint(stage, out=self.work)
            np.clip(self.work, self.lo, self.hi, out=self.work)
            np.copyto(self.buf, self.work, casting="unsafe")

    def from_fmu(self) -> None:
        if not self.native:
            np.copyto(self.stage, self.buf, casting="unsafe")


def _start_values(var: Any, size: int) -> np.ndarray:
    raw = getattr(var, "start", None)
    out = np.zeros(size)
    if raw is None:
        return out
    parts = str(raw).replace(",", " ").split()
    values = []
    for p in parts:
        if p in ("true", "false"):
            values.append(1.0 if p == "true" else 0.0)
            continue
        try:
            values.append(float(p))
        except ValueError:
            return out
    if len(values) == size:
        out[:] = values
    elif len(values) == 1:
        out[:] = values[0]
    return out


class SignalBus:
    """Moves one direction of signals (inputs or outputs) between numpy and the FMU.

    Built once; :meth:`write` and :meth:`read` allocate nothing and look nothing up by
    name: one C call per FMI type, conversions into preallocated buffers, then one
    ``numpy.take`` / ``numpy.put`` with the signal scales.
    """

    def __init__(self, signals: Sequence[Signal], fmi_version: int, dll: Any, *,
                 setter: bool) -> None:
        self.signals = tuple(signals)
        self.n = len(self.signals)
        order: dict[tuple[str, int], tuple[Any, int]] = {}
        for s in self.signals:
            order.setdefault((s.variable.type, s.variable.valueReference),
                             (s.variable, max(1, math.prod(s.shape)) if s.shape else 1))
        by_type: dict[str, list[tuple[Any, int]]] = {}
        for (t, _), item in order.items():
            by_type.setdefault(t, []).append(item)
        total = sum(size for items in by_type.values() for _, size in items)
        self.stage = np.zeros(max(total, 1))
        offsets: dict[tuple[str, int], int] = {}
        self.groups: list[_Group] = []
        pos = 0
        for t, items in by_type.items():
            start = pos
            for var, size in items:
                offsets[(t, var.valueReference)] = pos
                self.stage[pos:pos + size] = _start_values(var, size)
                pos += size
            self.groups.append(_Group(t, fmi_version, [v for v, _ in items],
                                      [s for _, s in items], dll, setter, self.stage[start:pos]))
        self.index = np.array([offsets[(s.variable.type, s.variable.valueReference)] + s.element
                               for s in self.signals], dtype=np.intp)
        self.scale = np.array([s.scale for s in self.signals], dtype=float)
        self.unit_scale = bool(np.all(self.scale == 1.0))
        self._scaled = np.zeros(max(self.n, 1))[:self.n]
        self.plain = (self.unit_scale and all(g.native for g in self.groups)
                      and len(self.groups) <= 1 and all(not s.shape for s in self.signals)
                      and np.array_equal(self.index, np.arange(self.n)))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.signals)

    def write(self, comp: Any, u: np.ndarray, fail: Any) -> None:
        """Scale, convert and set the input signals ``u``; ``fail(what, status)`` raises."""
        if self.unit_scale:
            self.stage.put(self.index, u, mode="clip")
        else:
            np.multiply(u, self.scale, out=self._scaled)
            self.stage.put(self.index, self._scaled, mode="clip")
        for g in self.groups:
            g.to_fmu("setting the inputs")
            status = g.call(comp)
            if status > 1:
                fail(f"setting the {g.type} inputs", status)

    def read(self, comp: Any, out: np.ndarray, fail: Any) -> None:
        """Get, convert and scale the output signals into ``out`` (shape ``(n,)``)."""
        for g in self.groups:
            status = g.call(comp)
            if status > 1:
                fail(f"reading the {g.type} outputs", status)
            g.from_fmu()
        self.stage.take(self.index, out=self._scaled, mode="clip")
        if not self.unit_scale:
            np.multiply(self._scaled, self.scale, out=self._scaled)
        np.copyto(out, self._scaled)

    def limits(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)`` of each signal in master units (declared min/max through the scale)."""
        lo = np.full(self.n, -np.inf)
        hi = np.full(self.n, np.inf)
        for i, s in enumerate(self.signals):
            vmin = _as_float(s.variable.min, -np.inf)
            vmax = _as_float(s.variable.max, np.inf)
            a, b = vmin / s.scale, vmax / s.scale
            lo[i], hi[i] = min(a, b), max(a, b)
        return lo, hi


def _as_float(value: Any, default: float) -> float:
    try:
        return float(value) if value is not None else default
    except (TypeError, ValueError):
        return default


def variables_of(path: str | Path) -> dict[str, Any]:
    """``{name: model variable}`` of the FMU at ``path`` (archive checked first)."""
    from ilc_cosim.plants.fmu_handles import read_fmu_description

    md, _, _ = read_fmu_description(Path(path))
    return {v.name: v for v in md.modelVariables}
