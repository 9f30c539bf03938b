"""Independent Newton-Euler inverse dynamics of the planar 3R arm, in plain numpy.

Used by the tests to cross-check the Lagrangian CasADi model in
``casadi_models/robot3r.py``. Nothing here uses CasADi: kinematics, accelerations and
the force/moment balances are written out by hand following the paper's equations
9-10 (Gao et al., section 3.2).

Conventions (those of ``robot3r.py``)
-------------------------------------
* ``q_i`` is the angle of link i relative to link i-1; absolute angles are
  ``phi_i = q_1 + ... + q_i``, measured from +x; gravity ``g`` acts along -y.
* ``F_{i-1,i}`` is the force that link i-1 exerts on link i at joint i (link 0 is the
  base); link i+1 pushes back on link i with ``-F_{i,i+1}``.
* Link 3's outer "neighbour" is the point payload (equation 10):
  ``m_pl a_tip = -F_43 - m_pl g e_y``, i.e. link 3 exerts
  ``F_{3,pl} = -F_43 = m_pl (a_tip + g e_y)`` on it. The payload is a point, so it
  carries no moment (``M_4 = 0``).
* ``M_i`` is the net torque that joint i applies to link i (motor torque minus
  viscous friction, ``tau_i - b_i qd_i``), with the reaction ``-M_i`` on link i-1.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["link_kinematics", "inverse_dynamics", "static_torque_stretched"]

_EY = np.array([0.0, 1.0])


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    """z component of the planar cross product ``a x b``."""
    return float(a[0] * b[1] - a[1] * b[0])


def _params(p: Mapping[str, float]) -> tuple[np.ndarray, ...]:
    m = np.array([p["m1"], p["m2"], p["m3"]], dtype=float)
    r = np.array([p["r1"], p["r2"], p["r3"]], dtype=float)
    rc = np.array([p["rc1"], p["rc2"], p["rc3"]], dtype=float)
    inertia = np.array([p["I1"], p["I2"], p["I3"]], dtype=float)
    b = np.array([p["b1"], p["b2"], p["b3"]], dtype=float)
    return m, r, rc, inertia, b


def link_kinematics(
    q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, p: Mapping[str, float]
) -> dict[str, np.ndarray]:
    """Positions and accelerations of the joints, centres of mass and tip.

    Parameters
    ----------
    q, qd, qdd : numpy.ndarray
        Relative joint angles (rad), rates (rad/s) and accelerations (rad/s^2), shape (3,).
    p : Mapping[str, float]
        Parameters by the names of ``robot3r.PARAMETERS``.

    Returns
    -------
    dict
        ``phi, phid, phidd`` (3,) absolute angles and their derivatives;
        ``joint`` (4, 2) positions of joints 1-3 and the tip; ``c`` (3, 2) centres of
        mass; ``a_joint`` (4, 2) and ``a_c`` (3, 2) their accelerations (m/s^2).
    """
    _, r, rc, _, _ = _params(p)
    phi = np.cumsum(q)
    phid = np.cumsum(qd)
    phidd = np.cumsum(qdd)
    joint = np.zeros((4, 2))
    a_joint = np.zeros((4, 2))
    c = np.zeros((3, 2))
    a_c = np.zeros((3, 2))
    for i in range(3):
        e = np.array([np.cos(phi[i]), np.sin(phi[i])])  # along link i
        n = np.array([-np.sin(phi[i]), np.cos(phi[i])])  # e rotated by +90 deg
        # A point at distance s along a rigid link rotating at phid, phidd:
        # a = a_joint + s * (phidd * n - phid**2 * e).
        rel_acc = phidd[i] * n - phid[i] ** 2 * e
        c[i] = joint[i] + rc[i] * e
        a_c[i] = a_joint[i] + rc[i] * rel_acc
        joint[i + 1] = joint[i] + r[i] * e
        a_joint[i + 1] = a_joint[i] + r[i] * rel_acc
    return {
        "phi": phi,
        "phid": phid,
        "phidd": phidd,
        "joint": joint,
        "c": c,
        "a_joint": a_joint,
        "a_c": a_c,
    }


def inverse_dynamics(
    q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, p: Mapping[str, float]
) -> np.ndarray:
    """Motor torques ``tau`` (N.m, shape (3,)) that produce ``qdd`` at ``(q, qd)``.

    Backward Newton-Euler recursion from the payload to the base. For link i
    (equation 9, moments taken about the link's centre of mass ``c_i``)::

        F_{i-1,i} - F_{i,i+1} - m_i g e_y = m_i a_ci
        M_i - M_{i+1} + (P_i - c_i) x F_{i-1,i} + (P_{i+1} - c_i) x (-F_{i,i+1})
            = I_i phidd_i

    with ``P_i`` the position of joint i, ``F_{3,4} = m_pl (a_tip + g e_y)``
    (equation 10) and ``M_4 = 0``; finally ``tau_i = M_i + b_i qd_i``.
    """
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    qdd = np.asarray(qdd, dtype=float)
    m, _, _, inertia, b = _params(p)
    g = float(p["g"])
    kin = link_kinematics(q, qd, qdd, p)
    joint, c, a_c = kin["joint"], kin["c"], kin["a_c"]
    # Force of link 3 on the payload, -F_43 (equation 10).
    f_out = float(p["m_pl"]) * (kin["a_joint"][3] + g * _EY)
    m_out = 0.0
    moments = np.zeros(3)
    for i in (2, 1, 0):
        f_in = m[i] * (a_c[i] + g * _EY) + f_out  # F_{i-1,i}
        moments[i] = (
            inertia[i] * kin["phidd"][i]
            + m_out
            - _cross(joint[i] - c[i], f_in)
            + _cross(joint[i + 1] - c[i], f_out)
        )
        f_out, m_out = f_in, moments[i]
    return moments + b * qd


def static_torque_stretched(p: Mapping[str, float]) -> np.ndarray:
    """Holding torques (N.m) of the arm stretched along +x (q = 0) at rest, closed form."""
    m, r, rc, _, _ = _params(p)
    g, m_pl = float(p["g"]), float(p["m_pl"])
    return g * np.array(
        [
            m[0] * rc[0] + m[1] * (r[0] + rc[1]) + m[2] * (r[0] + r[1] + rc[2])
            + m_pl * (r[0] + r[1] + r[2]),
            m[1] * rc[1] + m[2] * (r[1] + rc[2]) + m_pl * (r[1] + r[2]),
            m[2] * rc[2] + m_pl * r[2],
        ]
    )
