"""The plant backed directly by a CasADi :class:`~ilc_cosim.model.PlantModel`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ilc_cosim.exceptions import ConfigError
from ilc_cosim.model.discretise import rk4_substep
from ilc_cosim.model.plant_model import PlantModel
from ilc_cosim.plants.protocol import resolve_names

__all__ = ["CasadiPlant"]


class CasadiPlant:
    """A :class:`Plant` that integrates a :class:`PlantModel` with the RK4 step map.

    It evaluates the same RK4 substep function that the FMU's C code calls, so the two
    agree to rounding.

    Parameters
    ----------
    model : PlantModel
        The plant.
    parameters : Mapping[str, float] or None
        Parameter overrides by name.
    initial_state : Mapping[str, float] or None
        State start values by name (others take the model defaults).
    n_substeps : int
        RK4 substeps per communication step.
    inputs, outputs : sequence of str or None
        Subset/order of the model's inputs and outputs to expose (default: all).
    """

    def __init__(
        self,
        model: PlantModel,
        *,
        parameters: Mapping[str, float] | None = None,
        initial_state: Mapping[str, float] | None = None,
        n_substeps: int = 1,
        inputs: Sequence[str] | None = None,
        outputs: Sequence[str] | None = None,
    ) -> None:
        if isinstance(n_substeps, bool) or not isinstance(n_substeps, int) or n_substeps < 1:
            raise ConfigError(f"n_substeps: expected an integer >= 1, got {n_substeps!r}")
        self.model = model
        self.n_substeps = n_substeps
        self.p = model.parameter_vector(parameters)
        self.x0 = model.initial_state(initial_state)
        where = f"model {model.name!r}"
        self._in_idx = resolve_names(inputs, model.input_names, "input", where)
        self._out_idx = resolve_names(outputs, model.output_names, "output", where)
        self.input_names = tuple(model.input_names[i] for i in self._in_idx)
        self.output_names = tuple(model.output_names[i] for i in self._out_idx)
        self.velocity_of = {
            k: v for k, v in model.velocity_of.items()
            if k in self.output_names and v in self.output_names
        }
        self._substep = rk4_substep(model)
        self._output = model.output_function()
        self._u_full = np.zeros(model.nu)
        self.x = self.x0.copy()
        self.t = 0.0

    def reset(self) -> None:
        """Return to the initial state at t = 0."""
        self.x = self.x0.copy()
        self._u_full[:] = 0.0
        self.t = 0.0

    def read(self, out: np.ndarray) -> None:
        """Write the selected outputs at the current state into ``out``."""
        y = np.asarray(self._output(self.x, self._u_full, self.p)).ravel()
        out[:] = y[self._out_idx]

    def step(self, u: np.ndarray, dt: float) -> None:
        """Advance by ``dt`` with ``u`` held (``n_substeps`` RK4 substeps)."""
        self._u_full[self._in_idx] = u
        h = dt / self.n_substeps
        x = self.x
        for _ in range(self.n_substeps):
            x = self._substep(x, self._u_full, self.p, h)
        self.x = np.asarray(x).ravel()
        self.t += dt

    def close(self) -> None:
        """Nothing to release."""

    def __enter__(self) -> CasadiPlant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
