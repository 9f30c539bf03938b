"""Fixtures for the reliability tests: the misbehaving FMU, built with the C compiler."""

from __future__ import annotations

from pathlib import Path

import pytest
from fmu_testing import binary_member, compile_fmu_library, zip_fmu  # noqa: F401

FMUS = Path(__file__).parent / "fmus"

# Failure modes of the Misbehave FMU (its integer parameter ``mode``).
MODES = {"none": 0, "error": 1, "nan": 2, "hang": 3, "segfault": 4, "exit": 5, "leak": 6}


@pytest.fixture(scope="session")
def misbehave_parts(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    """The compiled shared library, its archive member name and the model description."""
    root = tmp_path_factory.mktemp("misbehave")
    lib = compile_fmu_library(FMUS / "misbehave.c", root / "Misbehave.so", opt="-O1")
    return {
        "lib": lib,
        "binary": binary_member("Misbehave"),
        "md": (FMUS / "modelDescription.xml").read_text(),
        "root": root,
    }


@pytest.fixture(scope="session")
def misbehave_fmu(misbehave_parts) -> Path:
    """The Misbehave FMU (no input limits declared)."""
    p = misbehave_parts
    return zip_fmu({"modelDescription.xml": p["md"].encode(), p["binary"]: p["lib"]},
                   p["root"] / "Misbehave.fmu")


@pytest.fixture(scope="session")
def limited_fmu(misbehave_parts) -> Path:
    """The Misbehave FMU whose input ``u`` declares min = -0.5, max = 0.5."""
    p = misbehave_parts
    md = p["md"].replace('<Real start="0"/>', '<Real start="0" min="-0.5" max="0.5"/>', 1)
    return zip_fmu({"modelDescription.xml": md.encode(), p["binary"]: p["lib"]},
                   p["root"] / "Limited.fmu")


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


@pytest.fixture()
def fmu_cache(tmp_path_factory: pytest.TempPathFactory, build_robot3r_fmu, monkeypatch) -> Path:
    """A private FMU cache holding the session's Robot3R FMU (never the repository's
    ``fmus/``); child processes inherit ``ILC_COSIM_FMU_DIR``."""
    import shutil

    from ilc_cosim.export import fmu_file_name

    root = tmp_path_factory.mktemp("fmu_cache")
    shutil.copy(build_robot3r_fmu(2, 1), root / fmu_file_name("Robot3R", 2, 1))
    monkeypatch.setenv("ILC_COSIM_FMU_DIR", str(root))
    return root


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
