"""ILC converges on an FMU this project did not build, through a variable mapping."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ilc_cosim.config import parse_experiment
from ilc_cosim.master.experiment import run_experiment


def mass_spring_experiment(fmu: Path, velocities: list[str], mode: str) -> dict:
    return {
        "name": "mass_spring",
        "iterations": 12,
        "plant": {
            "fmu": str(fmu), "inputs": ["F"], "outputs": ["pos"], "velocities": velocities,
            "monitor": [], "parameters": {"m": 1.0, "c": 0.5, "k": 4.0, "pos0": 0.0},
        },
        "trial": {"duration": 2.0, "step": 0.01},
        # starts at rest at pos = 0: no initial-condition error
        "reference": {"signals": {"pos": "0.1*(1 - cos(pi*t))"}},
        # current-trial PD feedback with kd^2 >= 2 kp m, so |S| < 1: monotonic learning
        "laws": [{"name": "pd", "type": "pd", "mode": mode, "kp": 20.0, "kd": 10.0}],
    }


@pytest.mark.parametrize(
    ("velocities", "mode"),
    [(["vel"], "current"), ([], "current")],
    ids=["velocity-output", "finite-difference"],
)
def test_ilc_converges_on_a_third_party_fmu(thirdparty_fmus, velocities, mode) -> None:
    cfg = parse_experiment(mass_spring_experiment(thirdparty_fmus["ok"], velocities, mode))
    result = run_experiment(cfg, quiet=True)
    lr = result.laws[0]
    curve = np.array([m.max_abs_error["pos"] for m in lr.metrics])
    assert lr.verdict.ok
    assert result.plant_info["model"] == "MassSpring"
    assert np.all(np.diff(curve) < 0), curve
    assert curve[-1] < 0.05 * curve[0], curve
    assert not result.warnings


def test_unknown_mapped_variable_names_close_matches(thirdparty_fmus) -> None:
    from ilc_cosim.exceptions import FmuError

    data = mass_spring_experiment(thirdparty_fmus["ok"], ["vel"], "current")
    data["plant"]["outputs"] = ["poss"]
    data["reference"]["signals"] = {"poss": "0*t"}
    with pytest.raises(FmuError, match="pos"):
        run_experiment(parse_experiment(data), quiet=True)
