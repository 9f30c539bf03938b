"""The paper's planar 3R arm in a vertical plane, derived from its Lagrangian.

Gao, Hong, Liu, Leng, Liu, "PD iterative self-learning control for 3R plane robot
trajectory tracking", sections 3 and 4.

Conventions
-----------
* theta_i (``q_i``) is the angle of link i relative to link i-1; theta_1 is measured
  from the +x axis. Absolute link angles are phi_1 = q1, phi_2 = q1 + q2,
  phi_3 = q1 + q2 + q3.
* Gravity ``g`` acts along -y (the arm moves in a vertical plane).
* Link i has mass m_i, length r_i, centre of mass at distance rc_i from joint i along
  the link, and moment of inertia I_i about its centre of mass.
* A point payload m_pl sits at the tip (equation 10 of the paper).
* tau_i is the torque of the motor at joint i, acting on link i (and its reaction on
  link i-1); viscous joint friction -b_i * qd_i acts at each joint.
* Outputs: joint angles q1..q3 (rad), joint rates qd1..qd3 (rad/s), tip position
  x, y (m, equations 7-8).

With q = qd = 0 the arm is stretched along +x and the tip is at x = r1 + r2 + r3 =
2.8 m, y = 0, the paper's initial position.
"""

from __future__ import annotations

import casadi as ca

from ilc_cosim.model.plant_model import PlantModel, Variable

__all__ = ["build_model", "energy_function", "kinematics", "energies", "PARAMETERS"]

#: Section 4 of the paper, plus the payload and friction that it leaves open. Inertias must
#: be > 0: with every I_i > 0 the mass matrix is positive definite for any masses >= 0.
PARAMETERS: tuple[Variable, ...] = (
    Variable("m1", "kg", "mass of link 1", 4.0, 0.0),
    Variable("m2", "kg", "mass of link 2", 3.0, 0.0),
    Variable("m3", "kg", "mass of link 3", 3.0, 0.0),
    Variable("r1", "m", "length of link 1", 1.0, 0.0),
    Variable("r2", "m", "length of link 2", 1.0, 0.0),
    Variable("r3", "m", "length of link 3", 0.8, 0.0),
    Variable("rc1", "m", "joint 1 to centre of mass of link 1", 0.5, 0.0),
    Variable("rc2", "m", "joint 2 to centre of mass of link 2", 0.5, 0.0),
    Variable("rc3", "m", "joint 3 to centre of mass of link 3", 0.4, 0.0),
    Variable("I1", "kg.m2", "inertia of link 1 about its centre of mass", 0.08, 0.0, True),
    Variable("I2", "kg.m2", "inertia of link 2 about its centre of mass", 0.2, 0.0, True),
    Variable("I3", "kg.m2", "inertia of link 3 about its centre of mass", 0.2, 0.0, True),
    Variable("g", "m/s2", "gravitational acceleration (along -y)", 9.8067, 0.0),
    Variable("m_pl", "kg", "point payload at the tip (not given in the paper)", 0.0, 0.0),
    Variable("b1", "N.m.s/rad", "viscous friction of joint 1", 0.0, 0.0),
    Variable("b2", "N.m.s/rad", "viscous friction of joint 2", 0.0, 0.0),
    Variable("b3", "N.m.s/rad", "viscous friction of joint 3", 0.0, 0.0),
)

STATES: tuple[Variable, ...] = (
    Variable("q1", "rad", "angle of link 1 from the +x axis", 0.0),
    Variable("q2", "rad", "angle of link 2 relative to link 1", 0.0),
    Variable("q3", "rad", "angle of link 3 relative to link 2", 0.0),
    Variable("qd1", "rad/s", "rate of joint 1", 0.0),
    Variable("qd2", "rad/s", "rate of joint 2", 0.0),
    Variable("qd3", "rad/s", "rate of joint 3", 0.0),
)

INPUTS: tuple[Variable, ...] = (
    Variable("tau1", "N.m", "torque of joint 1 motor", 0.0),
    Variable("tau2", "N.m", "torque of joint 2 motor", 0.0),
    Variable("tau3", "N.m", "torque of joint 3 motor", 0.0),
)

OUTPUTS: tuple[Variable, ...] = STATES + (
    Variable("x", "m", "tip position along x (equation 7)"),
    Variable("y", "m", "tip position along y (equation 8)"),
)


def kinematics(q: ca.SX, p: dict[str, ca.SX]) -> dict[str, ca.SX]:
    """Positions of the three centres of mass and the tip, as 2-vectors.

    Parameters
    ----------
    q : casadi.SX
        Relative joint angles (3,), rad.
    p : dict
        Parameter symbols by name.
    """
    phi = [q[0], q[0] + q[1], q[0] + q[1] + q[2]]
    r = [p["r1"], p["r2"], p["r3"]]
    rc = [p["rc1"], p["rc2"], p["rc3"]]
    out: dict[str, ca.SX] = {}
    joint = ca.vertcat(0, 0)
    for i in range(3):
        direction = ca.vertcat(ca.cos(phi[i]), ca.sin(phi[i]))
        out[f"c{i + 1}"] = joint + rc[i] * direction
        joint = joint + r[i] * direction
    out["tip"] = joint
    out["phi"] = ca.vertcat(*phi)
    return out


def energies(q: ca.SX, qd: ca.SX, p: dict[str, ca.SX]) -> tuple[ca.SX, ca.SX]:
    """Kinetic and potential energy ``(T, V)`` in J."""
    kin = kinematics(q, p)
    masses = [p["m1"], p["m2"], p["m3"]]
    inertias = [p["I1"], p["I2"], p["I3"]]
    phid = ca.jtimes(kin["phi"], q, qd)
    T = 0
    V = 0
    for i in range(3):
        pos = kin[f"c{i + 1}"]
        vel = ca.jtimes(pos, q, qd)
        T += 0.5 * masses[i] * ca.dot(vel, vel) + 0.5 * inertias[i] * phid[i] ** 2
        V += masses[i] * p["g"] * pos[1]
    tip_vel = ca.jtimes(kin["tip"], q, qd)
    T += 0.5 * p["m_pl"] * ca.dot(tip_vel, tip_vel)
    V += p["m_pl"] * p["g"] * kin["tip"][1]
    return T, V


def build_model() -> PlantModel:
    """Build the 3R arm as a :class:`~ilc_cosim.model.PlantModel`.

    The equations of motion follow from the Euler-Lagrange equations
    ``d/dt (dL/dqd) - dL/dq = tau - b * qd`` with ``L = T - V``, i.e.
    ``M(q) qdd = tau - b qd - (d(dL/dqd)/dq) qd + dL/dq``, solved for ``qdd``.
    """
    p_sym = ca.SX.sym("p", len(PARAMETERS))
    p = {v.name: p_sym[i] for i, v in enumerate(PARAMETERS)}
    x = ca.SX.sym("x", 6)
    u = ca.SX.sym("u", 3)
    q, qd = x[:3], x[3:]
    T, V = energies(q, qd, p)
    L = T - V
    dL_dqd = ca.gradient(L, qd)
    mass_matrix = ca.jacobian(dL_dqd, qd)
    friction = ca.vertcat(p["b1"], p["b2"], p["b3"]) * qd
    rhs = u - friction - ca.mtimes(ca.jacobian(dL_dqd, q), qd) + ca.gradient(L, q)
    qdd = ca.solve(mass_matrix, rhs)
    kin = kinematics(q, p)
    y = ca.vertcat(q, qd, kin["tip"])
    return PlantModel(
        name="Robot3R",
        states=STATES,
        inputs=INPUTS,
        outputs=OUTPUTS,
        parameters=PARAMETERS,
        x=x,
        u=u,
        p=p_sym,
        ode=ca.vertcat(qd, qdd),
        y=y,
        description=(
            "Planar 3R arm in a vertical plane under gravity (Gao et al., sections 3-4), "
            "Lagrangian dynamics, joint torques in, joint angles/rates and tip position out."
        ),
        velocity_of={"q1": "qd1", "q2": "qd2", "q3": "qd3"},
    )


def energy_function() -> ca.Function:
    """``(x, p) -> (T, V)``: kinetic and potential energy of the arm, J."""
    p_sym = ca.SX.sym("p", len(PARAMETERS))
    p = {v.name: p_sym[i] for i, v in enumerate(PARAMETERS)}
    x = ca.SX.sym("x", 6)
    T, V = energies(x[:3], x[3:], p)
    return ca.Function("energy", [x, p_sym], [T, V], ["x", "p"], ["T", "V"])
