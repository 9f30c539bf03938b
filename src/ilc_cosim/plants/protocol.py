"""The plant protocol the ILC master steps, and the name lookup every plant shares.

Signal convention (used throughout the package): a trial of duration ``T`` with
communication step ``dt`` has ``N = T / dt`` steps and ``N + 1`` samples at
``t_k = k dt``. Outputs are read at every sample; the input computed at ``t_k`` is
held constant over ``[t_k, t_k + dt)`` (zero-order hold: a sampled-data controller).
Arrays are ``(n_samples, n_signals)``; errors are ``reference - output``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from ilc_cosim.exceptions import ConfigError

__all__ = ["Plant", "resolve_names"]


@runtime_checkable
class Plant(Protocol):
    """What the ILC master needs from a plant (an FMU or a model).

    Attributes
    ----------
    input_names : tuple of str
        Names of the inputs, in the order of the ``u`` vectors passed to :meth:`step`.
    output_names : tuple of str
        Names of the outputs, in the order :meth:`read` writes them.
    velocity_of : Mapping[str, str]
        Known position-output -> velocity-output pairs (may be empty).
    """

    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    velocity_of: Mapping[str, str]

    def reset(self) -> None:
        """Return to the initial state at t = 0 (start of a trial)."""

    def read(self, out: np.ndarray) -> None:
        """Write the current outputs into ``out`` (shape ``(n_outputs,)``), in place."""

    def step(self, u: np.ndarray, dt: float) -> None:
        """Apply ``u`` (held constant) and advance the plant by ``dt`` seconds."""

    def close(self) -> None:
        """Release every resource (idempotent)."""


def resolve_names(
    requested: Sequence[str] | None, available: Sequence[str], kind: str, where: str
) -> list[int]:
    """Indices of ``requested`` names in ``available``, with a helpful error.

    Raises
    ------
    ConfigError
        If a name is unknown; the message lists close matches.
    """
    if requested is None:
        return list(range(len(available)))
    index = {n: i for i, n in enumerate(available)}
    out = []
    for name in requested:
        if name not in index:
            import difflib

            close = difflib.get_close_matches(name, list(available), n=3)
            hint = f"; close matches: {', '.join(close)}" if close else ""
            raise ConfigError(
                f"{where}: no {kind} named {name!r}{hint} (available: {', '.join(available)})"
            )
        out.append(index[name])
    return out
