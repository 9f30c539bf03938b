"""State snapshots and directional derivatives of an :class:`~ilc_cosim.plants.FmuPlant`
(the FMI calls the analysis uses, not the master's hot path)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ilc_cosim.exceptions import FmuError
from ilc_cosim.plants.fmu_handles import FmuState

__all__ = ["FmuExtras"]


class FmuExtras:
    """Mixin of :class:`~ilc_cosim.plants.FmuPlant`: get/set/free FMU state, directional
    derivatives, capability checks."""

    path: Any
    fmi_version: int
    t: float
    _fmu: Any
    _me: Any
    _attrs: dict[str, str]
    _states: dict[int, FmuState]
    _closed: bool

    def get_state(self) -> FmuState:
        """Snapshot the FMU's complete state (requires ``canGetAndSetFMUstate``)."""
        self._check_open()
        self._require("canGetAndSetFMUstate", "canGetAndSetFMUState", "getting the FMU state")
        try:
            ptr = (self._fmu.getFMUstate() if self.fmi_version == 2
                   else self._fmu.getFMUState())
        except Exception as exc:
            raise FmuError(f"{self.path}: getting the FMU state failed: {exc}") from exc
        state = FmuState(ptr, self.t, id(self))
        self._states[id(state)] = state
        return state

    def free_state(self, state: FmuState) -> None:
        """Release a snapshot taken by :meth:`get_state` (idempotent for this plant)."""
        if self._states.pop(id(state), None) is None or self._closed:
            return
        try:
            if self.fmi_version == 2:
                self._fmu.freeFMUstate(state.pointer)
            else:
                self._fmu.freeFMUState(state.pointer)
        except Exception as exc:
            raise FmuError(f"{self.path}: freeing the FMU state failed: {exc}") from exc

    def set_state(self, state: FmuState) -> None:
        """Restore a snapshot taken by :meth:`get_state` of this plant."""
        self._check_open()
        if (not isinstance(state, FmuState) or state.owner != id(self)
                or self._states.get(id(state)) is not state):
            raise FmuError(f"{self.path}: set_state needs a live state from this plant's get_state")
        try:
            if self.fmi_version == 2:
                self._fmu.setFMUstate(state.pointer)
            else:
                self._fmu.setFMUState(state.pointer)
        except Exception as exc:
            raise FmuError(f"{self.path}: setting the FMU state failed: {exc}") from exc
        self.t = state.time
        if self._me is not None:
            self._me.sync()

    def directional_derivative(
        self, unknowns: Sequence[str], knowns: Sequence[str], seed: Sequence[float] | np.ndarray
    ) -> np.ndarray:
        """Directional derivative ``sum_j d unknown_i / d known_j * seed_j`` at the current point.

        Parameters
        ----------
        unknowns : sequence of str
            Names of the differentiated variables (e.g. outputs, ``der(q1)``).
        knowns : sequence of str
            Names of the variables differentiated with respect to (inputs, states).
        seed : array_like
            One value per known.

        Returns
        -------
        numpy.ndarray
            One value per unknown.
        """
        self._check_open()
        self._require("providesDirectionalDerivative", "providesDirectionalDerivatives",
                      "directional derivatives")
        seed = np.asarray(seed, dtype=float).ravel()
        if seed.shape != (len(knowns),):
            raise FmuError(f"{self.path}: seed has {seed.size} entries, expected {len(knowns)} "
                           "(one per known)")
        vu = [self._variable(n, "unknown", real=True).valueReference for n in unknowns]
        vk = [self._variable(n, "known", real=True).valueReference for n in knowns]
        try:
            res = self._fmu.getDirectionalDerivative(vu, vk, list(seed))
        except Exception as exc:
            raise FmuError(f"{self.path}: directional derivative failed: "
                           f"{exc}{self._log_tail()}") from exc
        return np.array(res, dtype=float)

    def _require(self, fmi2_attr: str, fmi3_attr: str, what: str) -> None:
        attr = fmi2_attr if self.fmi_version == 2 else fmi3_attr
        if self._attrs.get(attr, "false") not in ("true", "1"):
            raise FmuError(f"{self.path}: the FMU does not support {what} ({attr} is not true)")

    def _free_states(self) -> None:
        for s in self._states.values():
            try:
                if self.fmi_version == 2:
                    self._fmu.freeFMUstate(s.pointer)
                else:
                    self._fmu.freeFMUState(s.pointer)
            except Exception:  # noqa: S110 - best effort while releasing
                pass
        self._states.clear()

