"""A small, generic description of a continuous-time plant in CasADi SX.

A :class:`PlantModel` holds the symbols of the states ``x``, inputs ``u`` and
parameters ``p``, the right-hand side ``dx/dt = f(x, u, p)`` and the outputs
``y = h(x, u, p)``, and one :class:`Variable` record (name, unit, description,
default) per entry of each vector. It knows nothing of FMUs or learning.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ilc_cosim.exceptions import ConfigError, ModelError

__all__ = ["Variable", "PlantModel"]


@dataclass(frozen=True)
class Variable:
    """One scalar signal or parameter of a plant model.

    Parameters
    ----------
    name : str
        Identifier, unique within the model (also the FMU variable name).
    unit : str
        Physical unit, e.g. ``"rad"``, ``"N.m"``, ``"kg"``; ``""`` if dimensionless.
    description : str
        One-line human-readable description.
    default : float
        Default value (parameters), start value (states); ignored for outputs.
    minimum : float or None
        Smallest physically meaningful value (parameters), or ``None``.
    exclusive_minimum : bool
        The value must be strictly greater than ``minimum`` (e.g. an inertia that keeps
        the mass matrix positive definite).
    """

    name: str
    unit: str = ""
    description: str = ""
    default: float = 0.0
    minimum: float | None = None
    exclusive_minimum: bool = False


def _names(variables: Sequence[Variable]) -> tuple[str, ...]:
    return tuple(v.name for v in variables)


@dataclass(frozen=True)
class PlantModel:
    """Continuous-time plant ``dx/dt = f(x, u, p)``, ``y = h(x, u, p)`` in CasADi SX.

    Parameters
    ----------
    name : str
        Model identifier (a valid C identifier; used as FMU model name).
    states, inputs, outputs, parameters : tuple of Variable
        Descriptions of the entries of ``x``, ``u``, ``y`` and ``p``, in order.
    x, u, p : casadi.SX
        Column symbols of the states, inputs and parameters.
    ode : casadi.SX
        State derivative ``f(x, u, p)``, same length as ``x``.
    y : casadi.SX
        Outputs ``h(x, u, p)``, one entry per output variable.
    description : str
        Free text for documentation and the FMU's modelDescription.xml.
    velocity_of : Mapping[str, str]
        Maps a position output to the output that is its time derivative (used by
        learning laws for the error rate), e.g. ``{"q1": "qd1"}``.
    """

    name: str
    states: tuple[Variable, ...]
    inputs: tuple[Variable, ...]
    outputs: tuple[Variable, ...]
    parameters: tuple[Variable, ...]
    x: ca.SX
    u: ca.SX
    p: ca.SX
    ode: ca.SX
    y: ca.SX
    description: str = ""
    velocity_of: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ModelError(f"model name must be a C identifier, got {self.name!r}")
        checks = (
            ("x", self.x, self.states),
            ("u", self.u, self.inputs),
            ("p", self.p, self.parameters),
            ("ode", self.ode, self.states),
            ("y", self.y, self.outputs),
        )
        for label, expr, variables in checks:
            if expr.shape != (len(variables), 1):
                raise ModelError(
                    f"model {self.name!r}: {label} has shape {expr.shape}, "
                    f"expected ({len(variables)}, 1) to match its variable list"
                )
        for label, sym in (("x", self.x), ("u", self.u), ("p", self.p)):
            if not sym.is_valid_input():
                raise ModelError(f"model {self.name!r}: {label} must be purely symbolic")
        all_names = (
            _names(self.states) + _names(self.inputs) + _names(self.outputs)
            + _names(self.parameters)
        )
        seen: set[str] = set()
        for n in all_names:
            if n in seen and n not in _names(self.outputs):
                raise ModelError(f"model {self.name!r}: variable name {n!r} is used twice")
            seen.add(n)
        for pos, vel in self.velocity_of.items():
            for n in (pos, vel):
                if n not in self.output_names:
                    raise ModelError(
                        f"model {self.name!r}: velocity_of names {n!r}, "
                        f"which is not an output ({', '.join(self.output_names)})"
                    )

    # -- names and default vectors -------------------------------------------------
    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the states, in order."""
        return _names(self.states)

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the inputs, in order."""
        return _names(self.inputs)

    @property
    def output_names(self) -> tuple[str, ...]:
        """Names of the outputs, in order."""
        return _names(self.outputs)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Names of the parameters, in order."""
        return _names(self.parameters)

    @property
    def nx(self) -> int:
        """Number of states."""
        return len(self.states)

    @property
    def nu(self) -> int:
        """Number of inputs."""
        return len(self.inputs)

    @property
    def ny(self) -> int:
        """Number of outputs."""
        return len(self.outputs)

    @property
    def np(self) -> int:
        """Number of parameters."""
        return len(self.parameters)

    def parameter_vector(self, overrides: Mapping[str, float] | None = None) -> np.ndarray:
        """Parameter values: the defaults with ``overrides`` applied, by name.

        Raises
        ------
        ConfigError
            If a name is not a parameter of the model, or a value is non-finite or
            below the parameter's stated minimum.
        """
        return _vector(self, self.parameters, overrides, "parameter")

    def initial_state(self, overrides: Mapping[str, float] | None = None) -> np.ndarray:
        """Initial state: the state defaults with ``overrides`` applied, by name."""
        return _vector(self, self.states, overrides, "state")

    # -- CasADi functions -------------------------------------------------------------
    def ode_function(self) -> ca.Function:
        """``f(x, u, p) -> dx/dt`` as a CasADi Function."""
        return ca.Function(
            "ode", [self.x, self.u, self.p], [self.ode], ["x", "u", "p"], ["xdot"]
        )

    def output_function(self) -> ca.Function:
        """``h(x, u, p) -> y`` as a CasADi Function."""
        return ca.Function("out", [self.x, self.u, self.p], [self.y], ["x", "u", "p"], ["y"])

    def output_jacobian_function(self) -> ca.Function:
        """``(x, u, p) -> (dy/dx, dy/du)`` (exact Jacobians of the outputs)."""
        return ca.Function(
            "out_jac",
            [self.x, self.u, self.p],
            [ca.jacobian(self.y, self.x), ca.jacobian(self.y, self.u)],
            ["x", "u", "p"],
            ["C", "D"],
        )


def _vector(
    model: PlantModel,
    variables: Sequence[Variable],
    overrides: Mapping[str, float] | None,
    kind: str,
) -> np.ndarray:
    values = np.array([v.default for v in variables], dtype=float)
    index = {v.name: i for i, v in enumerate(variables)}
    for name, value in (overrides or {}).items():
        if name not in index:
            import difflib

            close = difflib.get_close_matches(name, list(index), n=3)
            hint = f"; close matches: {', '.join(close)}" if close else ""
            raise ConfigError(
                f"model {model.name!r} has no {kind} named {name!r}{hint} "
                f"(expected one of: {', '.join(index)})"
            )
        try:
            fval = float(value)
        except (TypeError, ValueError):
            raise ConfigError(
                f"{kind} {name!r} of model {model.name!r}: expected a number, got {value!r}"
            ) from None
        if not np.isfinite(fval):
            raise ConfigError(f"{kind} {name!r} of model {model.name!r}: got non-finite {fval}")
        var = variables[index[name]]
        if var.minimum is not None and (
            fval < var.minimum or (var.exclusive_minimum and fval == var.minimum)
        ):
            bound = ">" if var.exclusive_minimum else ">="
            raise ConfigError(
                f"{kind} {name!r} of model {model.name!r}: expected {bound} {var.minimum}, "
                f"got {fval}"
            )
        values[index[name]] = fval
    return values
