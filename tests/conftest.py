"""Shared pytest fixtures."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def build_robot3r_fmu(tmp_path_factory: pytest.TempPathFactory) -> Callable[..., Path]:
    """Factory ``(fmi_version=2, n_substeps=1) -> Path`` of a Robot3R FMU, built once per
    session into a temporary directory (never the repository's ``fmus/``)."""
    from ilc_cosim.fmu import export_fmu
    from ilc_cosim.model import load_builtin_model

    root = tmp_path_factory.mktemp("fmus")
    cache: dict[tuple[int, int], Path] = {}

    def build(fmi_version: int = 2, n_substeps: int = 1) -> Path:
        key = (fmi_version, n_substeps)
        if key not in cache:
            path = root / f"Robot3R_fmi{fmi_version}_n{n_substeps}.fmu"
            cache[key] = export_fmu(
                load_builtin_model("robot3r"), path, fmi_version=fmi_version, n_substeps=n_substeps
            )
        return cache[key]

    return build
