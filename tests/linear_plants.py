"""Small plants implementing the Plant protocol, shared by the tests."""

from __future__ import annotations

import numpy as np


class ScalarDelayPlant:
    """y(t_{k+1}) = g u(t_k): a one-step delay with gain g (no state beyond y)."""

    input_names = ("u",)
    output_names = ("y",)
    velocity_of: dict = {}

    def __init__(self, g: float) -> None:
        self.g = g
        self.y = 0.0

    def reset(self) -> None:
        self.y = 0.0

    def read(self, out: np.ndarray) -> None:
        out[0] = self.y

    def step(self, u: np.ndarray, dt: float) -> None:
        self.y = self.g * float(u[0])

    def close(self) -> None:
        pass


class LinearPlant:
    """x_{k+1} = A x_k + B u_k, y_k = C x_k, exposing the Plant protocol."""

    velocity_of: dict = {}

    def __init__(self, a, b, c, inputs=("u",), outputs=("q", "qd")) -> None:
        self.a, self.b, self.c = (np.atleast_2d(np.asarray(m, float)) for m in (a, b, c))
        self.input_names, self.output_names = tuple(inputs), tuple(outputs)
        self.x = np.zeros(self.a.shape[0])

    def reset(self) -> None:
        self.x = np.zeros(self.a.shape[0])

    def read(self, out: np.ndarray) -> None:
        out[:] = self.c @ self.x

    def step(self, u: np.ndarray, dt: float) -> None:
        self.x = self.a @ self.x + self.b @ np.asarray(u, float)

    def close(self) -> None:
        pass
