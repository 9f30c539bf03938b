"""Desired trajectories: closed-form expressions of ``t`` or a CSV file.

Expressions are parsed into CasADi SX by a small whitelist evaluator (numbers, ``t``,
``pi``, ``e``, ``+ - * / **``, and ``sin cos tan exp log sqrt tanh sinh cosh asin acos
atan atan2 abs min max``), never by ``eval``. An expression may use the names of
constants given alongside it (e.g. link lengths) and of signals defined *before* it,
so the paper's tip path is written with the joint references::

    q1 = "sin(pi*t/6)"
    x  = "r1*cos(q1) + r2*cos(q1 + q2) + r3*cos(q1 + q2 + q3)"

Rates are exact derivatives of the expressions; for CSV data they are central finite
differences (``numpy.gradient``, second order inside, first order at the ends).
"""

from __future__ import annotations

import ast
import csv
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from ilc_cosim.exceptions import ConfigError

__all__ = ["Reference", "parse_expression", "time_grid"]

_FUNCTIONS = {
    "sin": ca.sin, "cos": ca.cos, "tan": ca.tan, "exp": ca.exp, "log": ca.log,
    "sqrt": ca.sqrt, "tanh": ca.tanh, "sinh": ca.sinh, "cosh": ca.cosh, "asin": ca.asin,
    "acos": ca.acos, "atan": ca.atan, "atan2": ca.atan2, "abs": ca.fabs,
    "min": ca.fmin, "max": ca.fmax,
}
_ARITY = {"atan2": 2, "min": 2, "max": 2}  # every other function takes one argument
_CONSTANTS = {"pi": math.pi, "e": math.e}
_MAX_EXPRESSION = 2000  # characters
_BINOPS = {
    ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b, ast.Div: lambda a, b: a / b,
    ast.Pow: lambda a, b: a**b,
}


def parse_expression(text: str, t: ca.SX, names: Mapping[str, ca.SX | float], where: str) -> ca.SX:
    """Parse ``text`` into an SX expression of ``t`` (and of the given ``names``).

    Raises
    ------
    ConfigError
        Naming ``where`` (e.g. ``"reference.q1 in paper.toml"``) and the offending part.
    """
    if len(text) > _MAX_EXPRESSION:
        raise ConfigError(
            f"{where}: expression of {len(text)} characters; expected at most {_MAX_EXPRESSION}"
        )
    try:
        tree = ast.parse(text, mode="eval")
    except (SyntaxError, RecursionError, MemoryError, ValueError) as exc:
        msg = getattr(exc, "msg", None) or type(exc).__name__
        raise ConfigError(f"{where}: cannot parse expression {text!r}: {msg}") from None

    def walk(node: ast.AST) -> ca.SX:
        if isinstance(node, ast.Expression):
            return walk(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not (
            isinstance(node.value, bool)
        ):
            try:
                return ca.SX(float(node.value))
            except OverflowError:
                raise ConfigError(f"{where}: number too large in {text!r}") from None
        if isinstance(node, ast.Name):
            if node.id == "t":
                return t
            if node.id in names:
                return ca.SX(names[node.id]) if not isinstance(names[node.id], ca.SX) else (
                    names[node.id]
                )
            if node.id in _CONSTANTS:
                return ca.SX(_CONSTANTS[node.id])
            raise ConfigError(
                f"{where}: unknown name {node.id!r} in {text!r} (known: t, pi, e"
                + "".join(f", {n}" for n in names) + ")"
            )
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            return _BINOPS[type(node.op)](walk(node.left), walk(node.right))
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            value = walk(node.operand)
            return -value if isinstance(node.op, ast.USub) else value
        if (
            isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
            and node.func.id in _FUNCTIONS and not node.keywords
        ):
            arity = _ARITY.get(node.func.id, 1)
            if len(node.args) != arity:
                raise ConfigError(
                    f"{where}: {node.func.id}() takes {arity} argument"
                    f"{'s' if arity > 1 else ''}, got {len(node.args)} in {text!r}"
                )
            return _FUNCTIONS[node.func.id](*(walk(a) for a in node.args))
        raise ConfigError(
            f"{where}: unsupported syntax {ast.unparse(node)!r} in {text!r} "
            f"(allowed: numbers, t, + - * / **, and {', '.join(_FUNCTIONS)})"
        )

    try:
        return walk(tree)
    except (RecursionError, MemoryError):
        raise ConfigError(f"{where}: expression {text[:60]!r}... is nested too deeply") from None


def time_grid(duration: float, step: float) -> np.ndarray:
    """Samples ``t_k = k * step``, ``k = 0..N`` with ``N = duration / step`` (s).

    Raises
    ------
    ConfigError
        If the step does not divide the duration (to 1e-9 relative).
    """
    if not (math.isfinite(duration) and duration > 0):
        raise ConfigError(f"trial.duration: expected a finite number > 0 s, got {duration!r}")
    if not (math.isfinite(step) and step > 0):
        raise ConfigError(f"trial.step: expected a finite number > 0 s, got {step!r}")
    n = round(duration / step)
    if n < 1 or abs(n * step - duration) > 1e-9 * duration:
        raise ConfigError(
            f"trial.step {step!r} s does not divide trial.duration {duration!r} s "
            f"into a whole number of steps"
        )
    return np.arange(n + 1) * step


@dataclass(frozen=True)
class Reference:
    """Desired signals over a trial.

    Parameters
    ----------
    expressions : Mapping[str, str]
        Signal name -> expression of ``t`` (ordered; later ones may use earlier names).
    constants : Mapping[str, float]
        Named constants usable in expressions (e.g. link lengths, m).
    csv_path : str or None
        Alternative to ``expressions``: a CSV file with a ``t`` column (s) and one
        column per signal.
    source : str
        Where the definition came from, for error messages.
    """

    expressions: Mapping[str, str] = field(default_factory=dict)
    constants: Mapping[str, float] = field(default_factory=dict)
    csv_path: str | None = None
    source: str = "reference"

    def __post_init__(self) -> None:
        if bool(self.expressions) == bool(self.csv_path):
            raise ConfigError(
                f"{self.source}: give either signal expressions or a csv file, not "
                + ("both" if self.expressions else "neither")
            )
        for name, value in self.constants.items():
            if not (isinstance(name, str) and name.isidentifier()):
                raise ConfigError(f"{self.source}: constant {name!r}: expected a name an "
                                  "expression can use (a letter or _, then letters, digits, _)")
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                math.isfinite(value)
            ):
                raise ConfigError(f"{self.source}: constant {name!r}: expected a finite number")
        if self.expressions:
            self._functions()  # validate now

    def _functions(self) -> tuple[tuple[str, ...], ca.Function]:
        t = ca.SX.sym("t")
        known: dict[str, ca.SX | float] = dict(self.constants)
        exprs = []
        for name, text in self.expressions.items():
            if not isinstance(text, str):
                raise ConfigError(f"{self.source}.{name}: expected an expression string")
            ex = parse_expression(text, t, known, f"{self.source}.{name}")
            known[name] = ex
            exprs.append(ex)
        values = ca.vertcat(*exprs)
        rates = ca.jacobian(values, t)
        return tuple(self.expressions), ca.Function("ref", [t], [values, rates])

    @property
    def signal_names(self) -> tuple[str, ...]:
        """Names of the desired signals."""
        if self.expressions:
            return tuple(self.expressions)
        return self._read_csv()[0]

    def _read_csv(self) -> tuple[tuple[str, ...], np.ndarray]:
        path = Path(self.csv_path or "")
        try:
            with path.open(newline="") as fh:
                rows = list(csv.reader(fh))
        except OSError as exc:
            raise ConfigError(f"{self.source}: cannot read csv file {path}: {exc}") from None
        if len(rows) < 3 or not rows[0] or rows[0][0].strip() != "t":
            raise ConfigError(
                f"{path}: expected a header starting with 't' and at least 2 data rows"
            )
        header = tuple(h.strip() for h in rows[0][1:])
        body = [r for r in rows[1:] if r]
        for i, r in enumerate(body, start=2):
            if len(r) != len(header) + 1:
                raise ConfigError(
                    f"{path}: line {i} has {len(r)} fields, expected {len(header) + 1}"
                )
        try:
            data = np.array([[float(v) for v in r] for r in body], dtype=float)
        except ValueError as exc:
            raise ConfigError(f"{path}: non-numeric value ({exc})") from None
        if data.shape[1] != len(header) + 1 or not np.all(np.isfinite(data)):
            raise ConfigError(f"{path}: expected {len(header) + 1} finite numbers per row")
        if np.any(np.diff(data[:, 0]) <= 0):
            raise ConfigError(f"{path}: column t must increase strictly")
        return header, data

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Desired values and rates on the grid ``t``, each ``(len(t), n_signals)``."""
        if self.expressions:
            names, fun = self._functions()
            values, rates = fun.map(len(t))(t[None, :])
            values, rates = np.asarray(values).T.copy(), np.asarray(rates).T.copy()
            for kind, arr in (("value", values), ("rate", rates)):
                bad = ~np.isfinite(arr)
                if bad.any():
                    k, j = np.argwhere(bad)[0]
                    raise ConfigError(
                        f"{self.source}.{names[j]}: the {kind} is {arr[k, j]} at t = {t[k]:g} s; "
                        "a reference must be finite over the whole trial"
                    )
            return values, rates
        header, data = self._read_csv()
        if t[0] < data[0, 0] - 1e-12 or t[-1] > data[-1, 0] + 1e-12:
            raise ConfigError(
                f"{self.csv_path}: covers t in [{data[0, 0]}, {data[-1, 0]}] s, "
                f"the trial needs [{t[0]}, {t[-1]}] s"
            )
        values = np.column_stack([np.interp(t, data[:, 0], data[:, i + 1])
                                  for i in range(len(header))])
        rates = np.gradient(values, t, axis=0)
        return values, rates
