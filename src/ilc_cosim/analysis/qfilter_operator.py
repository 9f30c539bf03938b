"""The zero-phase Q-filter as the linear operator it is on a trial signal, with its adjoint.

``method = "dct"``: ``Q = C^T diag(|H(w_k)|^2) C`` with ``C`` the orthonormal DCT-II, so
``Q = Q^T`` and applying it is its own adjoint.

``method = "filtfilt"``: :meth:`ilc_cosim.learning.QFilter.apply` is ``scipy.signal.filtfilt``
with odd-reflection padding of ``p`` samples. Every stage of it is linear in the signal
``x`` (M samples):

1. **extension** ``E``: ``[2 x_0 - x_p .. 2 x_0 - x_1, x, 2 x_M-1 - x_M-2 .. ]``
   (``M + 2p`` samples; a sparse matrix);
2. **forward pass** ``L``: ``lfilter(b, a, v, zi = zi * v_0) = F v + h v_0``, with ``F`` the
   causal IIR filter from rest and ``h`` the response to the initial state ``zi``
   (``lfilter_zi``): linear in ``v`` because the initial state scales with ``v_0``;
3. **reversal** ``R``, the same pass ``L`` again, ``R`` again, and the **trim** of the
   ``p`` padded samples at each end.

So ``Q = Trim R L R L E`` and ``Q^T = E^T L^T R L^T R Trim^T``, with
``L^T w = F^T w + e_0 (h . w)`` and ``F^T = R F R`` (the transpose of a causal filter from
rest is the same filter run backwards). Nothing is formed densely: one application costs
four ``lfilter`` calls over the padded signal, for any number of columns at once.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ilc_cosim.exceptions import ConfigError
from ilc_cosim.learning.filters import QFilter

__all__ = ["QFilterOperator"]


class QFilterOperator:
    """``Q`` and ``Q^T`` of a :class:`~ilc_cosim.learning.QFilter` on ``n_samples`` samples.

    Parameters
    ----------
    q_filter : QFilter
    n_samples : int
        Samples ``M`` of the trial signal (``N + 1``).
    dt : float
        Communication step, s.

    Notes
    -----
    Arrays are ``(n_samples, ...)``: the filter acts along axis 0 on every column, as
    :meth:`QFilter.apply` does.
    """

    def __init__(self, q_filter: QFilter, n_samples: int, dt: float) -> None:
        from scipy.signal import lfilter_zi

        if n_samples < 2:
            raise ConfigError(f"QFilterOperator: expected at least 2 samples, got {n_samples}")
        self.q_filter = q_filter
        self.n_samples = int(n_samples)
        self.dt = float(dt)
        self.symmetric = q_filter.method == "dct"
        if self.symmetric:
            self._gains = q_filter.dct_gains(self.n_samples, dt)
            return
        b, a = q_filter.coefficients(dt)
        self._b, self._a = b, a
        m = self.n_samples
        p = min(3 * max(len(a), len(b)), m - 1)
        self._pad = p
        self._ext = _odd_extension(m, p)
        self._zi = lfilter_zi(b, a)
        self._h = self._initial_state_response(m + 2 * p)

    def _initial_state_response(self, length: int) -> np.ndarray:
        from scipy.signal import lfilter

        y, _ = lfilter(self._b, self._a, np.zeros(length), zi=self._zi)
        return y

    # -- one pass and its transpose ----------------------------------------------------
    def _pass(self, v: np.ndarray) -> np.ndarray:
        from scipy.signal import lfilter

        y = lfilter(self._b, self._a, v, axis=0)
        return y + self._h.reshape(-1, *([1] * (v.ndim - 1))) * v[:1]

    def _pass_adjoint(self, w: np.ndarray) -> np.ndarray:
        from scipy.signal import lfilter

        out = lfilter(self._b, self._a, w[::-1], axis=0)[::-1].copy()
        out[0] += np.tensordot(self._h, w, axes=(0, 0))
        return out

    # -- the operator --------------------------------------------------------------------
    def apply(self, x: np.ndarray) -> np.ndarray:
        """``Q x`` (equals :meth:`QFilter.apply` up to rounding)."""
        x = np.asarray(x, float)
        self._check(x)
        shape = x.shape
        flat = x.reshape(self.n_samples, -1)
        if self.symmetric:
            return self._dct_apply(flat).reshape(shape)
        v = self._ext @ flat
        v = self._pass(v)[::-1]
        v = self._pass(v)[::-1]
        p = self._pad
        out = v[p:v.shape[0] - p] if p else v
        return np.ascontiguousarray(out).reshape(shape)

    def apply_adjoint(self, y: np.ndarray) -> np.ndarray:
        """``Q^T y``."""
        y = np.asarray(y, float)
        self._check(y)
        shape = y.shape
        flat = y.reshape(self.n_samples, -1)
        if self.symmetric:
            return self._dct_apply(flat).reshape(shape)
        p = self._pad
        w = np.zeros((self.n_samples + 2 * p, flat.shape[1]))
        w[p:p + self.n_samples] = flat
        w = self._pass_adjoint(w[::-1])
        w = self._pass_adjoint(w[::-1])
        out = self._ext.T @ w
        return np.ascontiguousarray(out).reshape(shape)

    def _dct_apply(self, flat: np.ndarray) -> np.ndarray:
        from scipy.fft import dct, idct

        coef = dct(flat, type=2, axis=0, norm="ortho")
        return idct(self._gains[:, None] * coef, type=2, axis=0, norm="ortho")

    def dense(self) -> np.ndarray:
        """``Q`` as an ``(M, M)`` matrix (short signals only)."""
        return self.apply(np.eye(self.n_samples))

    def _check(self, x: np.ndarray) -> None:
        if x.shape[0] != self.n_samples:
            raise ConfigError(f"QFilterOperator: expected {self.n_samples} samples along "
                              f"axis 0, got {x.shape[0]}")


def _odd_extension(m: int, p: int) -> sp.csr_matrix:
    """The sparse ``(m + 2p, m)`` matrix of scipy's ``odd_ext`` with ``p`` samples a side."""
    rows, cols, vals = [], [], []
    for i in range(p):  # left: 2 x_0 - x_{p - i}
        rows += [i, i]
        cols += [0, p - i]
        vals += [2.0, -1.0]
    for j in range(m):
        rows.append(p + j)
        cols.append(j)
        vals.append(1.0)
    for i in range(p):  # right: 2 x_{m-1} - x_{m-2-i}
        rows += [p + m + i, p + m + i]
        cols += [m - 1, m - 2 - i]
        vals += [2.0, -1.0]
    return sp.csr_matrix((vals, (rows, cols)), shape=(m + 2 * p, m))
