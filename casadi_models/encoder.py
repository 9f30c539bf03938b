"""An incremental encoder on one joint: quantised angle and a velocity estimate.

The angle is quantised to ``counts`` steps per revolution (rounded to the nearest
count): ``q_meas = round(q counts / 2 pi) 2 pi / counts`` (2^14 counts: 3.8e-4 rad).
The velocity is estimated from the counts by a tracking loop (the "PLL" observer of
encoder interfaces), which differentiates the counts and low-passes the result:

    dq_hat/dt  = qd_est + 2 zeta w_v (q_meas - q_hat)
    dqd_est/dt = w_v^2 (q_meas - q_hat)                 w_v = 2 pi f_v

A type-2 loop: on a ramp its estimate has no steady error whatever the sampling, and
on the arm's 0.2-1 rad/s motions its gain error is ~ (w / w_v)^2 < 1e-4 with the
default f_v = 25 Hz (a higher bandwidth passes more count noise to the learning).
Why not a plain filtered difference ``(q_meas - z) / T_v``: sampled with the angle
held over each communication step it is biased (by 10 % at T_v = 5 h), and a PD-type
learning law converges to the error that balances ``kp e + kd de = 0``, so a biased
rate leaves a biased angle (0.06 rad on the arm, measured). ``q_meas`` depends
directly on the input angle (feedthrough); ``qd_est`` is a state (no feedthrough).
"""

from __future__ import annotations

import math

import casadi as ca

from ilc_cosim.model.plant_model import PlantModel, Variable

__all__ = ["build_model", "PARAMETERS"]

PARAMETERS: tuple[Variable, ...] = (
    Variable("counts", "1", "counts per revolution", 2.0**14, 0.0, True),
    Variable("f_v", "Hz", "bandwidth of the velocity tracking loop", 25.0, 0.0, True),
    Variable("zeta", "1", "damping of the velocity tracking loop", 1.0, 0.0, True),
)


def build_model() -> PlantModel:
    """Build the encoder as a :class:`~ilc_cosim.model.PlantModel`."""
    p_sym = ca.SX.sym("p", len(PARAMETERS))
    counts, f_v, zeta = p_sym[0], p_sym[1], p_sym[2]
    x = ca.SX.sym("x", 2)
    u = ca.SX.sym("u", 1)
    step = 2 * math.pi / counts
    q_meas = ca.floor(u[0] / step + 0.5) * step
    w_v = 2 * math.pi * f_v
    miss = q_meas - x[0]
    return PlantModel(
        name="Encoder",
        states=(Variable("q_hat", "rad", "angle of the tracking loop", 0.0),
                Variable("qd_est", "rad/s", "velocity estimate from the counts", 0.0)),
        inputs=(Variable("q", "rad", "true joint angle", 0.0),),
        outputs=(Variable("q_meas", "rad", "quantised joint angle"),
                 Variable("qd_est", "rad/s", "velocity estimate from the counts")),
        parameters=PARAMETERS,
        x=x,
        u=u,
        p=p_sym,
        ode=ca.vertcat(x[1] + 2 * zeta * w_v * miss, w_v**2 * miss),
        y=ca.vertcat(q_meas, x[1]),
        description="Incremental encoder: quantised angle, tracking-loop velocity estimate.",
    )
