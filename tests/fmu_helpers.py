"""Trial runner shared by the FMU tests."""

from __future__ import annotations

import numpy as np

GRAVITY_ISH = np.array([30.0, 10.0, 2.0])


def torque(t: float) -> np.ndarray:
    """A non-trivial joint torque (N.m): sinusoids plus gravity-compensation-like offsets."""
    return np.array([20 * np.sin(t), 5 * np.cos(2 * t), 2 * np.sin(3 * t)]) + GRAVITY_ISH


def run_trial(plant, duration: float = 10.0, dt: float = 1e-3, u_fn=torque) -> np.ndarray:
    """Outputs ``(N + 1, n_outputs)`` of one trial of the plant from its current state."""
    n = int(round(duration / dt))
    y = np.zeros((n + 1, len(plant.output_names)))
    for k in range(n):
        plant.read(y[k])
        plant.step(u_fn(k * dt), dt)
    plant.read(y[n])
    return y
