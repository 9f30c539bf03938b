"""Helpers of the results tests (a plain module: ``from conftest import`` would find
whichever conftest.py was imported last)."""

from __future__ import annotations

from ilc_cosim.config import ExperimentConfig, PlantConfig, StopConfig, TrialConfig
from ilc_cosim.learning import FixedGains, LearningLaw
from ilc_cosim.reference import Reference


def tiny_config() -> ExperimentConfig:
    return ExperimentConfig(
        name="tiny",
        plant=PlantConfig(model="robot3r", inputs=("u",), outputs=("y",), velocities=(),
                          monitor=()),
        trial=TrialConfig(duration=1.0, step=0.01),
        reference=Reference(expressions={"y": "sin(2*pi*t)"}),
        laws=(
            LearningLaw("p", FixedGains(kp=0.5, kd=0.0), mode="previous", lead=1),
            LearningLaw("fast", FixedGains(kp=0.9, kd=0.0), mode="previous", lead=1),
        ),
        iterations=6,
        stop=StopConfig(divergence_factor=1e12),
    )


def scale_metrics(
    metrics: list[dict], factor: float, *, law: str | None = None, signal: str | None = None,
    iteration: int | None = None, column: str | None = None,
) -> list[dict]:
    """Copies of ``metrics`` with the selected values multiplied by ``factor``."""
    out = []
    for row in metrics:
        row = dict(row)
        hit = all(sel is None or row[key] == sel
                  for key, sel in (("law", law), ("signal", signal), ("iteration", iteration)))
        if hit:
            for col in ("max_abs_error", "rms_error"):
                if column is None or col == column:
                    row[col] *= factor
        out.append(row)
    return out
