"""Gain functions of PD-type learning laws: fixed gains and the paper's self-learning gains.

A gain function maps the current error ``e`` (one entry per tracked signal) to the
proportional and derivative gains ``(kp(e), kd(e))`` as CasADi SX expressions, so one
definition serves the trial loop, the convergence analysis (by differentiation) and
code generation.

The paper's self-learning gains (equations 3 and 4), per signal i::

    kp_i(e) = a_p + b_p * (1 - sech(c_p * e))
    kd_i(e) = a_d + b_d / (1 + c_d * exp(d_d * e))
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

import casadi as ca

from ilc_cosim.exceptions import ConfigError

__all__ = ["FixedGains", "SelfLearningGains", "GainFunction", "as_gain_tuple"]


def as_gain_tuple(
    name: str, value: float | Sequence[float], n: int | None = None, *, positive: bool = False
) -> tuple[float, ...]:
    """Validate a scalar or per-signal gain and return it as a tuple of floats.

    Parameters
    ----------
    name : str
        Parameter name, used in error messages.
    value : float or sequence of float
        One value for all signals, or one per signal.
    n : int or None
        Required length, if known.
    positive : bool
        Require ``> 0`` instead of ``>= 0``.

    Raises
    ------
    ConfigError
        If a value is not a number, is non-finite, negative (or not positive), or the
        length is wrong.
    """
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        values: tuple = (value,)
    elif isinstance(value, Sequence) and not isinstance(value, (str, bytes)):
        values = tuple(value)
    else:
        raise ConfigError(f"{name}: expected a number or a list of numbers, got {value!r}")
    if not values:
        raise ConfigError(f"{name}: expected at least one value, got an empty list")
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"{name}: expected numbers, got {v!r}")
        fv = float(v)
        if not math.isfinite(fv):
            raise ConfigError(f"{name}: expected finite values, got {fv}")
        if fv < 0 or (positive and fv == 0):
            bound = "> 0" if positive else ">= 0"
            raise ConfigError(f"{name}: expected values {bound}, got {fv}")
        out.append(fv)
    if n is not None and len(out) not in (1, n):
        raise ConfigError(f"{name}: expected 1 or {n} values, got {len(out)}")
    return tuple(out)


def _per_signal(values: tuple[float, ...], n: int) -> ca.DM:
    if len(values) == 1:
        return ca.DM([values[0]] * n)
    if len(values) != n:
        raise ConfigError(f"expected 1 or {n} gain values, got {len(values)}")
    return ca.DM(list(values))


@dataclass(frozen=True)
class FixedGains:
    """Constant gains of the conventional PD-type law (paper, equation 1).

    Parameters
    ----------
    kp : tuple of float
        Proportional gains (one, or one per tracked signal), input units per error unit
        (N·m/rad for the 3R arm).
    kd : tuple of float
        Derivative gains, input units per error-rate unit (N·m·s/rad).
    """

    kp: tuple[float, ...]
    kd: tuple[float, ...]

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, as_gain_tuple(f.name, getattr(self, f.name)))

    @property
    def lengths(self) -> dict[str, int]:
        """Number of values of each parameter (1: shared by all signals)."""
        return {f.name: len(getattr(self, f.name)) for f in fields(self)}

    def expressions(self, e: ca.SX) -> tuple[ca.SX, ca.SX]:
        """``(kp(e), kd(e))`` as SX column vectors of the length of ``e``."""
        n = e.shape[0]
        return ca.SX(_per_signal(self.kp, n)), ca.SX(_per_signal(self.kd, n))

    def bounds(self, n: int) -> tuple[tuple[ca.DM, ca.DM], tuple[ca.DM, ca.DM]]:
        """Range ``((kp_min, kp_max), (kd_min, kd_max))`` the gains can take."""
        kp, kd = _per_signal(self.kp, n), _per_signal(self.kd, n)
        return (kp, kp), (kd, kd)


@dataclass(frozen=True)
class SelfLearningGains:
    """The paper's error-dependent gains (equations 3-4).

    ``kp(e) = a_p + b_p (1 - sech(c_p e))`` ranges over ``[a_p, a_p + b_p)`` with its
    minimum ``a_p`` at ``e = 0``; ``kd(e) = a_d + b_d / (1 + c_d exp(d_d e))`` ranges over
    ``(a_d, a_d + b_d)`` and equals ``a_d + b_d / (1 + c_d)`` at ``e = 0``. The paper asks
    all constants to be positive; zero is allowed here for ``b_p``, ``b_d`` (fixed gains
    as a special case), ``a_p``, ``a_d``, ``c_p`` and ``d_d``; ``c_d`` must be > 0.

    Parameters
    ----------
    a_p, b_p : tuple of float
        Proportional gain offset and span (N·m/rad for the 3R arm).
    c_p : tuple of float
        Steepness of kp in the error (1/error unit, 1/rad).
    a_d, b_d : tuple of float
        Derivative gain offset and span (N·m·s/rad).
    c_d : tuple of float
        Shape constant of kd (dimensionless, > 0).
    d_d : tuple of float
        Steepness of kd in the error (1/rad).
    """

    a_p: tuple[float, ...]
    b_p: tuple[float, ...]
    c_p: tuple[float, ...]
    a_d: tuple[float, ...]
    b_d: tuple[float, ...]
    c_d: tuple[float, ...]
    d_d: tuple[float, ...]

    def __post_init__(self) -> None:
        for f in fields(self):
            value = as_gain_tuple(f.name, getattr(self, f.name), positive=f.name == "c_d")
            object.__setattr__(self, f.name, value)

    @property
    def lengths(self) -> dict[str, int]:
        """Number of values of each parameter (1: shared by all signals)."""
        return {f.name: len(getattr(self, f.name)) for f in fields(self)}

    def expressions(self, e: ca.SX) -> tuple[ca.SX, ca.SX]:
        """``(kp(e), kd(e))`` as SX column vectors (elementwise in ``e``)."""
        n = e.shape[0]
        a_p, b_p, c_p = (_per_signal(getattr(self, k), n) for k in ("a_p", "b_p", "c_p"))
        a_d, b_d, c_d, d_d = (
            _per_signal(getattr(self, k), n) for k in ("a_d", "b_d", "c_d", "d_d")
        )
        kp = a_p + b_p * (1 - 1 / ca.cosh(c_p * e))
        kd = a_d + b_d / (1 + c_d * ca.exp(d_d * e))
        return kp, kd

    def bounds(self, n: int) -> tuple[tuple[ca.DM, ca.DM], tuple[ca.DM, ca.DM]]:
        """Range ``((kp_min, kp_max), (kd_min, kd_max))`` the gains can take."""
        a_p, b_p = _per_signal(self.a_p, n), _per_signal(self.b_p, n)
        a_d, b_d = _per_signal(self.a_d, n), _per_signal(self.b_d, n)
        return (a_p, a_p + b_p), (a_d, a_d + b_d)


GainFunction = FixedGains | SelfLearningGains
