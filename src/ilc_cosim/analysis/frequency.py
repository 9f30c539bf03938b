"""Frequency-domain view of current-trial PD learning at an LTI operating point.

With the PD term acting inside the trial (``mode="current"``) and the stored input set to
the applied one, the trial-to-trial map of the input (and, for SISO plants, of the error)
is the loop's sensitivity ``S = (I + K P)^{-1}``: an error component at frequency ``w``
is multiplied by ``S(jw)`` (continuous view) or ``S(e^{jw dt})`` (sampled plant) each
trial. ``P`` is the plant from the input to ``[positions; velocities]`` and ``K = [Kp, Kd]``
(so ``K P = (kp + kd s) P_q`` for a plant whose velocity output is ``s`` times its
position output).

Because ``K P`` is strictly proper, ``S -> I`` at high frequency: high-frequency error is
learned very slowly. For a double integrator ``m q'' = u``, ``|S(jw)| < 1`` for every
``w`` iff ``kd^2 >= 2 kp m`` (:func:`double_integrator_bound`). For a sampled plant the
discrete Bode integral ``int log|S| dw >= 0`` forbids ``|S| < 1`` everywhere: there is
always a band with ``|S| > 1`` (usually near the Nyquist frequency).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ilc_cosim.exceptions import ConfigError

__all__ = [
    "SensitivityResponse",
    "sensitivity_system",
    "sensitivity_response",
    "double_integrator_bound",
    "frozen_symbol_rate",
]


@dataclass(frozen=True)
class SensitivityResponse:
    """Largest singular value of ``S`` over frequency.

    Attributes
    ----------
    omega : ndarray
        Frequencies, rad/s.
    magnitude : ndarray
        ``sigma_max(S(jw))`` (or of ``S(e^{jw dt})``) at ``omega``.
    high_frequency_limit : float
        ``sigma_max(S)`` as ``w -> inf`` (continuous) or at the Nyquist frequency (sampled).
    amplifying_bands : tuple of (float, float)
        Frequency intervals (rad/s, ends on the grid) where ``sigma_max(S) > 1``.
    peak : float
        ``max sigma_max(S)`` on the grid.
    """

    omega: np.ndarray
    magnitude: np.ndarray
    high_frequency_limit: float
    amplifying_bands: tuple[tuple[float, float], ...]
    peak: float

    def to_dict(self) -> dict:
        """JSON-ready summary (without the arrays)."""
        return {
            "high_frequency_limit": self.high_frequency_limit,
            "amplifying_bands_rad_s": [list(b) for b in self.amplifying_bands],
            "peak": self.peak,
        }


def sensitivity_system(plant, kp: np.ndarray, kd: np.ndarray | None = None):
    """``S = (I + K P)^{-1}`` with ``K = [diag(kp), diag(kd)]`` as a ``control.StateSpace``.

    Parameters
    ----------
    plant : control.StateSpace
        Continuous or discrete plant from ``n`` inputs to ``n`` positions, followed (when
        ``kd`` is given) by their ``n`` velocities.
    kp, kd : array_like, shape (n,)
        Proportional and derivative gains (input units per rad and per rad/s).
    """
    import control

    kp = np.atleast_1d(np.asarray(kp, float))
    n = kp.size
    gain = np.diag(kp) if kd is None else np.hstack([np.diag(kp), np.diag(np.atleast_1d(kd))])
    if plant.ninputs != n or plant.noutputs != gain.shape[1]:
        raise ConfigError(
            f"sensitivity_system: expected a plant with {n} inputs and {gain.shape[1]} "
            f"outputs, got {plant.ninputs} and {plant.noutputs}"
        )
    dt = plant.dt
    loop = control.ss([], [], [], gain, dt) * plant
    return control.feedback(control.ss([], [], [], np.eye(n), dt), loop, sign=-1)


def _bands(omega: np.ndarray, mask: np.ndarray) -> tuple[tuple[float, float], ...]:
    bands = []
    start = None
    for i, m in enumerate(mask):
        if m and start is None:
            start = omega[i]
        if not m and start is not None:
            bands.append((float(start), float(omega[i - 1])))
            start = None
    if start is not None:
        bands.append((float(start), float(omega[-1])))
    return tuple(bands)


def sensitivity_response(sens, omega: np.ndarray | None = None) -> SensitivityResponse:
    """``sigma_max(S)`` over ``omega`` (rad/s) with ``control.frequency_response``.

    The default grid is logarithmic up to the Nyquist frequency (sampled) or to 1e4 rad/s.
    """
    import control

    if omega is None:
        top = np.pi / sens.dt if sens.isdtime(strict=True) else 1e4
        omega = np.logspace(-2, np.log10(top), 600)
    omega = np.asarray(omega, float)
    resp = control.frequency_response(sens, omega)
    fr = np.asarray(resp.frdata).reshape(sens.noutputs, sens.ninputs, omega.size)
    mag = np.array([np.linalg.svd(fr[:, :, i], compute_uv=False)[0] for i in range(omega.size)])
    if sens.isdtime(strict=True):
        nyq = control.frequency_response(sens, [np.pi / sens.dt])
        hf_mat = np.asarray(nyq.frdata).reshape(sens.noutputs, sens.ninputs)
    else:
        hf_mat = np.asarray(sens.D)
    hf = float(np.linalg.svd(hf_mat, compute_uv=False)[0])
    mask = mag > 1.0 + 1e-12
    return SensitivityResponse(
        omega=omega, magnitude=mag, high_frequency_limit=hf,
        amplifying_bands=_bands(omega, mask), peak=float(mag.max()),
    )


def double_integrator_bound(kp: float, m: float) -> float:
    """Smallest ``kd`` with ``|S(jw)| <= 1`` for all ``w`` on ``m q'' = u``: ``sqrt(2 kp m)``."""
    if kp < 0 or m <= 0:
        raise ConfigError(f"double_integrator_bound: expected kp >= 0 and m > 0, got {kp}, {m}")
    return float(np.sqrt(2.0 * kp * m))


def frozen_symbol_rate(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, k: np.ndarray, dt: float, *,
    current: bool, previous: bool, lead: int = 1, n_freq: int = 300,
) -> tuple[float, float]:
    """Largest ``rho(T(e^{jw dt}))`` over frequency of the frozen LTI trial-to-trial symbol.

    ``T(z) = (I + [current] K P(z))^{-1} (I - [previous] z^lead K P(z))`` with
    ``P(z) = C (zI - A)^{-1} B``. For a long trial, an error component at frequency ``w``
    grows or decays like ``T(e^{jw dt})^j``, so ``||T^j||^(1/j)`` tends to this rate over
    the iterations of an experiment (until ``j`` becomes comparable with the trial length,
    after which the finite-horizon ``rho(T)`` takes over).

    Returns
    -------
    rate : float
    omega : float
        Frequency (rad/s) where it is attained.
    """
    omega = np.linspace(0.0, np.pi / dt, n_freq)
    zs = np.exp(1j * omega * dt)
    nx, nu = b.shape
    eye = np.eye(nu)
    best, where = 0.0, 0.0
    for w, z in zip(omega, zs, strict=True):
        try:
            kp_ = k @ c @ np.linalg.solve(z * np.eye(nx) - a, b)
        except np.linalg.LinAlgError:
            continue  # a pole on the unit circle (e.g. an integrator at w = 0)
        t = eye - z**lead * kp_ if previous else eye.astype(complex)
        if current:
            t = np.linalg.solve(eye + kp_, t)
        rho = float(np.max(np.abs(np.linalg.eigvals(t))))
        if rho > best:
            best, where = rho, float(w)
    return best, where


def learning_symbol_rate(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, kc: np.ndarray, kl: np.ndarray, dt: float,
    *, lead: int = 0, store_applied: bool = True, forgetting: float = 0.0,
    q_gain: np.ndarray | None = None, n_freq: int = 400,
) -> tuple[float, float, np.ndarray, np.ndarray]:
    """Frozen-time symbol of the whole learning map (:class:`~ilc_cosim.analysis.
    learning_map.LearningMap`) and its largest spectral radius over frequency.

    ``T(z) = Q(w) ((1 - phi) Sigma(z) - z^lead Kl P(z) (I + Kc P(z))^{-1})`` with
    ``P(z) = C (zI - A)^{-1} B``, ``Sigma = (I + Kc P)^{-1}`` when the applied input is
    stored, else ``I``, and ``Q(w)`` the zero-phase Q-filter's real gain ``|H|^2``.

    Parameters
    ----------
    q_gain : ndarray or None
        ``Q(w)`` at the ``n_freq`` frequencies ``w = linspace(0, pi/dt, n_freq)`` (1 if None).

    Returns
    -------
    rate : float
        ``max_w rho(T(e^{jw dt}))``.
    omega_at : float
        Where it is attained, rad/s.
    omega : ndarray
        The frequency grid, rad/s.
    radius : ndarray
        ``rho(T(e^{jw dt}))`` on the grid.
    """
    omega = np.linspace(0.0, np.pi / dt, n_freq)
    zs = np.exp(1j * omega * dt)
    nx, nu = b.shape
    eye = np.eye(nu)
    keep = 1.0 - forgetting
    radius = np.zeros(n_freq)
    for i, z in enumerate(zs):
        try:
            p = c @ np.linalg.solve(z * np.eye(nx) - a, b)
        except np.linalg.LinAlgError:
            radius[i] = np.nan  # a pole on the unit circle (e.g. an integrator at w = 0)
            continue
        closed = np.linalg.inv(eye + kc @ p)
        t = keep * (closed if store_applied else eye) - z**lead * (kl @ p @ closed)
        if q_gain is not None:
            t = q_gain[i] * t
        radius[i] = float(np.max(np.abs(np.linalg.eigvals(t))))
    finite = np.where(np.isfinite(radius), radius, -1.0)
    j = int(np.argmax(finite))
    return float(finite[j]), float(omega[j]), omega, radius
