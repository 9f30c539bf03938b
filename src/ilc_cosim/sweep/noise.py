"""A plant wrapper that adds seeded Gaussian measurement noise to what the master reads."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ilc_cosim.exceptions import ConfigError
from ilc_cosim.plants.protocol import Plant

__all__ = ["NoisyPlant"]


class NoisyPlant:
    """Wrap a :class:`~ilc_cosim.plants.Plant`: ``read`` adds ``N(0, std_i^2)`` to output i.

    The plant itself evolves without noise; only the measurement the master sees is
    noisy. The generator is seeded once and not reset between trials (each trial sees
    fresh noise); a new wrapper with the same seed repeats the same sequence.

    Parameters
    ----------
    plant : Plant
        The wrapped plant (the caller keeps ownership; :meth:`close` closes it).
    std : Mapping[str, float]
        Standard deviation per output name (output units: rad, rad/s, m); others 0.
    seed : int or numpy.random.SeedSequence
        Seed of the noise generator.
    """

    def __init__(self, plant: Plant, std: Mapping[str, float],
                 seed: int | np.random.SeedSequence) -> None:
        unknown = [k for k in std if k not in plant.output_names]
        if unknown:
            raise ConfigError(f"noise: no output named {unknown[0]!r} "
                              f"(have: {', '.join(plant.output_names)})")
        bad = [k for k, v in std.items() if not (np.isfinite(v) and v >= 0)]
        if bad:
            raise ConfigError(f"noise.{bad[0]}: expected a std >= 0, got {std[bad[0]]!r}")
        self._plant = plant
        self.input_names = plant.input_names
        self.output_names = plant.output_names
        self.velocity_of = plant.velocity_of
        self._std = np.array([float(std.get(n, 0.0)) for n in plant.output_names])
        self._rng = np.random.default_rng(seed)
        self._noise = np.empty(len(self._std))

    def reset(self) -> None:
        """Reset the wrapped plant (the noise sequence continues)."""
        self._plant.reset()

    def read(self, out: np.ndarray) -> None:
        """Write the outputs plus noise into ``out``, in place."""
        self._plant.read(out)
        self._rng.standard_normal(out=self._noise)
        self._noise *= self._std
        out += self._noise

    def step(self, u: np.ndarray, dt: float) -> None:
        """Advance the wrapped plant."""
        self._plant.step(u, dt)

    def close(self) -> None:
        """Close the wrapped plant."""
        self._plant.close()
