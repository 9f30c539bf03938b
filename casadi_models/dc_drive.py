"""A DC drive for one joint of the arm: armature voltage in, joint torque out.

Armature circuit ``L di/dt = u - R i - k_e n qd`` (back-EMF of the motor, which turns
``n`` times faster than the joint), motor torque ``k_t i`` through a gearbox of ratio
``n`` (lossless), limited to ``|tau| <= tau_max`` at the joint (the drive's current
limit seen at the output shaft). The rotor inertia is left out (lumped into the link
inertias), so the drive has one state, the current; its electrical time constant is
``L / R`` (4 ms with the defaults). The torque depends on the state only: the drive
has no direct feedthrough, which is what lets a system master step it before or after
the arm without an algebraic loop.

At steady current the drive maps voltage to torque as ``tau = (n k_t / R)(u - k_e n qd)``:
a gain of 10 N m/V and an electrical damping of ``n^2 k_t k_e / R`` = 50 N m s/rad
with the defaults.
"""

from __future__ import annotations

import casadi as ca

from ilc_cosim.model.plant_model import PlantModel, Variable

__all__ = ["build_model", "PARAMETERS"]

PARAMETERS: tuple[Variable, ...] = (
    Variable("R", "Ohm", "armature resistance", 0.5, 0.0, True),
    Variable("L", "H", "armature inductance", 2e-3, 0.0, True),
    Variable("kt", "N.m/A", "motor torque constant", 0.05, 0.0),
    Variable("ke", "V.s/rad", "motor back-EMF constant", 0.05, 0.0),
    Variable("n", "1", "gear ratio (motor turns per joint turn)", 100.0, 0.0, True),
    Variable("tau_max", "N.m", "torque limit at the joint", 300.0, 0.0),
)


def build_model() -> PlantModel:
    """Build the drive as a :class:`~ilc_cosim.model.PlantModel`."""
    p_sym = ca.SX.sym("p", len(PARAMETERS))
    p = {v.name: p_sym[i] for i, v in enumerate(PARAMETERS)}
    x = ca.SX.sym("x", 1)
    u = ca.SX.sym("u", 2)
    current, volts, qd = x[0], u[0], u[1]
    di = (volts - p["R"] * current - p["ke"] * p["n"] * qd) / p["L"]
    torque = ca.fmin(ca.fmax(p["n"] * p["kt"] * current, -p["tau_max"]), p["tau_max"])
    return PlantModel(
        name="DcDrive",
        states=(Variable("i", "A", "armature current", 0.0),),
        inputs=(Variable("u", "V", "armature voltage", 0.0),
                Variable("qd", "rad/s", "joint rate (for the back-EMF)", 0.0)),
        outputs=(Variable("tau", "N.m", "joint torque (limited)"),
                 Variable("i", "A", "armature current")),
        parameters=PARAMETERS,
        x=x,
        u=u,
        p=p_sym,
        ode=ca.vertcat(di),
        y=ca.vertcat(torque, current),
        description="DC drive: voltage -> armature current -> limited joint torque "
                    "through a gearbox, back-EMF from the joint rate.",
    )
