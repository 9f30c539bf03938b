"""How numbers and quantities are printed in the report (tables, summary, captions)."""

from __future__ import annotations

import math

from ilc_cosim.report.style import pretty_unit

__all__ = ["fmt", "quantity", "si_quantity"]


def fmt(v: object, digits: int = 4) -> str:
    """A value as the tables print it: floats to ``digits`` significant digits, with an
    exponent outside [1e-3, 1e5); lists joined by commas; None as ``-``."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "inf" if v > 0 else ("-inf" if v < 0 else "nan")
        if v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e5):
            return f"{v:.{digits - 1}e}"
        return f"{v:.{digits}g}"
    if isinstance(v, (list, tuple)):
        return ", ".join(fmt(x, digits) for x in v)
    return str(v)


def quantity(v: float, unit: str | None, digits: int = 4) -> str:
    """``v`` with its unit: ``3.928e-03 rad``."""
    u = pretty_unit(unit)
    return fmt(float(v), digits) + ("" if u == "-" else f" {u}")


_PREFIXES = ((1e9, "G"), (1e6, "M"), (1e3, "k"), (1.0, ""), (1e-3, "m"), (1e-6, "µ"))


def si_quantity(v: float, unit: str | None, digits: int = 3) -> str:
    """``v`` with an SI prefix on its unit: 28500 N·m -> ``28.5 kN·m``."""
    u = pretty_unit(unit)
    if u == "-" or not math.isfinite(v) or v == 0 or u in ("rad", "rad/s"):
        return quantity(v, unit, digits)
    for scale, prefix in _PREFIXES:
        if abs(v) >= scale:
            return f"{v / scale:.{digits}g} {prefix}{u}"
    return quantity(v, unit, digits)
