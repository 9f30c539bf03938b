"""Fixtures for the reliability tests: the misbehaving FMU, built with the C compiler."""

from __future__ import annotations

from pathlib import Path

import pytest
from fmu_testing import binary_member, compile_fmu_library, zip_fmu  # noqa: F401
from reliability_helpers import MODES, misbehave_experiment, small_paper_toml  # noqa: F401

FMUS = Path(__file__).parent / "fmus"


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
