"""Q-filters applied to the stored input between trials."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ilc_cosim.exceptions import ConfigError

__all__ = ["QFilter"]


@dataclass(frozen=True)
class QFilter:
    """Zero-phase low-pass Butterworth Q-filter (forward-backward, ``scipy.signal.filtfilt``).

    The forward-backward pass doubles the effective order and has zero phase, so it does
    not shift the learned input in time; its magnitude response is ``|H(jw)|^2`` of the
    Butterworth design. Edges use odd-reflection padding (scipy's default, ``padlen``
    clipped to the trial length).

    Parameters
    ----------
    cutoff : float
        Cut-off frequency of the single-pass design, Hz (> 0).
    order : int
        Order of the single-pass Butterworth design (1..8).
    """

    cutoff: float
    order: int = 2

    def __post_init__(self) -> None:
        c = self.cutoff
        if isinstance(c, bool) or not isinstance(c, (int, float)) or not (
            math.isfinite(c) and c > 0
        ):
            raise ConfigError(f"q_filter.cutoff: expected a finite number > 0 Hz, got {c!r}")
        if isinstance(self.order, bool) or not isinstance(self.order, int) or not (
            1 <= self.order <= 8
        ):
            raise ConfigError(f"q_filter.order: expected an integer in 1..8, got {self.order!r}")

    def coefficients(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Numerator and denominator of the single-pass digital filter at step ``dt`` (s)."""
        from scipy.signal import butter

        nyquist = 0.5 / dt
        if self.cutoff >= nyquist:
            raise ConfigError(
                f"q_filter.cutoff: expected below the Nyquist frequency {nyquist:g} Hz "
                f"of the step {dt:g} s, got {self.cutoff:g} Hz"
            )
        b, a = butter(self.order, self.cutoff / nyquist)
        return b, a

    def apply(self, signal: np.ndarray, dt: float) -> np.ndarray:
        """Filter ``signal`` (n_samples, n_signals) along time, zero phase."""
        from scipy.signal import filtfilt

        b, a = self.coefficients(dt)
        padlen = min(3 * max(len(a), len(b)), signal.shape[0] - 1)
        return filtfilt(b, a, signal, axis=0, padlen=padlen)
