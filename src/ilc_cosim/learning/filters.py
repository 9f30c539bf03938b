"""Q-filters applied to the stored input between trials.

Two zero-phase low-pass filters with the magnitude ``|H(e^{jw})|^2`` of a Butterworth
design run forward and backward:

* ``method = "dct"`` (default): the magnitude applied in the DCT-II domain of the trial
  signal (even-symmetric edges). The lifted operator is symmetric with eigenvalues
  ``|H(w_k)|^2`` in ``[0, 1]`` at ``w_k = pi k / M``: ``||Q||_2 <= 1`` on every trial
  length, constants pass unchanged. A contraction by construction, so it can never be
  the cause of trial-to-trial growth.
* ``method = "filtfilt"``: ``scipy.signal.filtfilt`` with odd-reflection padding (the
  usual signal-processing choice). It passes linear trends unchanged, but on a finite
  trial it is *not* a contraction: on 10 s at 1 ms, ``||Q||_2`` is 4.5 (5 Hz) to 14.5
  (0.5 Hz) from edge effects, and its spectral radius exceeds 1 (1.0126 at 50 Hz), so
  applied every trial it alone makes an edge mode grow. Kept for comparison and for the
  paper's literal experiment.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ilc_cosim.exceptions import ConfigError

__all__ = ["QFilter"]


METHODS = ("dct", "filtfilt")


@functools.lru_cache(maxsize=32)
def _dct_gains(q: QFilter, n_samples: int, dt: float) -> np.ndarray:
    from scipy.signal import freqz

    b, a = q.coefficients(dt)
    w = np.pi * np.arange(n_samples) / n_samples
    _, h = freqz(b, a, worN=w)
    gains = np.abs(h) ** 2
    gains.setflags(write=False)
    return gains


@dataclass(frozen=True)
class QFilter:
    """Zero-phase low-pass Butterworth Q-filter.

    Zero phase, so it does not shift the learned input in time; its magnitude response is
    ``|H(e^{jw})|^2`` of the single-pass Butterworth design (-6 dB at ``cutoff``). See the
    module docstring for the two ``method`` s and why ``"dct"`` is the default.

    Parameters
    ----------
    cutoff : float
        Cut-off frequency of the single-pass design, Hz (> 0, below Nyquist).
    order : int
        Order of the single-pass Butterworth design (1..8).
    method : {"dct", "filtfilt"}
        ``"dct"``: magnitude applied in the DCT-II domain (a contraction, ``||Q|| <= 1``);
        ``"filtfilt"``: scipy's forward-backward filter with odd padding (``padlen``
        clipped to the trial length).
    """

    cutoff: float
    order: int = 2
    method: str = "dct"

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
        if self.method not in METHODS:
            raise ConfigError(f"q_filter.method: expected one of {', '.join(METHODS)}, "
                              f"got {self.method!r}")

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

    def dct_gains(self, n_samples: int, dt: float) -> np.ndarray:
        """``|H(e^{j w_k})|^2`` at the DCT-II frequencies ``w_k = pi k / n_samples``
        (computed once per filter, trial length and step; read-only)."""
        return _dct_gains(self, int(n_samples), float(dt))

    def apply(self, signal: np.ndarray, dt: float) -> np.ndarray:
        """Filter ``signal`` (n_samples, n_signals) along time, zero phase."""
        if self.method == "dct":
            from scipy.fft import dct, idct

            gains = self.dct_gains(signal.shape[0], dt)
            shape = (-1,) + (1,) * (np.ndim(signal) - 1)
            return idct(gains.reshape(shape) * dct(signal, type=2, axis=0, norm="ortho"),
                        type=2, axis=0, norm="ortho")
        from scipy.signal import filtfilt

        b, a = self.coefficients(dt)
        padlen = min(3 * max(len(a), len(b)), signal.shape[0] - 1)
        return filtfilt(b, a, signal, axis=0, padlen=padlen)
