"""Helpers of the reliability tests (a plain module: ``from conftest import`` would find
whichever conftest.py was imported last)."""

from __future__ import annotations

from pathlib import Path

# Failure modes of the Misbehave FMU (its integer parameter ``mode``).
MODES = {"none": 0, "error": 1, "nan": 2, "hang": 3, "segfault": 4, "exit": 5, "leak": 6}


def misbehave_experiment(fmu: Path, mode: str = "none", *, fail_at: float = 0.05,
                         fail_trial: int = 1, iterations: int = 4,
                         isolated: bool | None = False, timeout: float = 60.0, laws: int = 1,
                         duration: float = 0.1, **plant: object) -> dict:
    """An experiment dict (for ``parse_experiment``) on the Misbehave FMU; ``isolated``
    None leaves the key out (the default: isolated); ``plant`` adds keys to [plant]."""
    table = {
        "fmu": str(fmu), "inputs": ["u"], "outputs": ["y"], "velocities": ["v"],
        "monitor": [], "isolated": isolated, "timeout": timeout,
        "parameters": {"mode": MODES[mode], "fail_at": fail_at, "fail_trial": fail_trial},
        **plant,
    }
    if isolated is None:
        del table["isolated"]
    return {
        "name": "misbehave",
        "iterations": iterations,
        "plant": table,
        "trial": {"duration": duration, "step": 0.001},
        "reference": {"signals": {"y": "0.1*(1 - cos(10*pi*t))"}},
        "laws": [{"name": f"pd{i}", "type": "pd", "kp": 5.0, "kd": 2.0} for i in range(laws)],
    }


def small_paper_toml(backend: str = "fmu", *, duration: float = 0.2, iterations: int = 4,
                     parameters: str = "m_pl = 0.0") -> str:
    """The paper experiment shortened (0.2 s trials, 4 iterations, aligned start), with
    ``parameters`` (TOML lines) as its ``[plant.parameters]``."""
    from ilc_cosim.config import builtin_toml_text

    return (builtin_toml_text("paper-literal")
            .replace('backend = "fmu"', f'backend = "{backend}"')
            .replace("duration = 10.0", f"duration = {duration!r}")
            .replace("iterations = 30", f"iterations = {iterations}")
            .replace("align_start = false", "align_start = true")
            .replace("m_pl = 0.0", parameters, 1))
