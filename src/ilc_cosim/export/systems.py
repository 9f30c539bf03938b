"""Built-in systems of FMUs, exported from the project's CasADi models and written as SSP.

``arm_with_drives``: the paper's arm (``casadi_models/robot3r.py``), a DC drive per joint
(``dc_drive.py``: voltage -> current -> limited torque through a gearbox, back-EMF from
the joint rate) and an encoder per joint (``encoder.py``: 2^14 counts per revolution,
filtered-difference velocity)::

    drive<j>.u (V, a plant input)
    drive<j>.tau -> arm.tau<j>      arm.qd<j> -> drive<j>.qd      arm.q<j> -> enc<j>.q

Torque limits 300 / 150 / 50 N m (joints 1-3) are parameter bindings of the SSP.
:func:`ensure_system` builds it into the FMU cache (``<fmus>/systems/``) on demand and
rebuilds it only when a source it is made from changes (like :func:`ensure_fmu`).
"""

from __future__ import annotations

import hashlib
import json
import tempfile
from importlib import metadata
from pathlib import Path

from ilc_cosim.exceptions import BuildError, ConfigError
from ilc_cosim.export import codegen
from ilc_cosim.export.exporter import default_fmu_dir, export_fmu
from ilc_cosim.export.ssp_writer import ComponentSpec, ConnectionSpec, write_ssp

__all__ = ["BUILTIN_SYSTEMS", "ensure_system", "build_arm_with_drives"]

#: torque limits of the drives, N m (as the paper experiment's joint torque limits)
TORQUE_LIMITS = (300.0, 150.0, 50.0)
BUILTIN_SYSTEMS = ("arm_with_drives",)
_MODELS = {"arm_with_drives": ("robot3r", "dc_drive", "encoder")}


def build_arm_with_drives(path: Path, *, counts: float = 2.0**14) -> Path:
    """Export the arm, three drives and three encoders and write the SSP ``path``."""
    from ilc_cosim.model import load_builtin_model

    with tempfile.TemporaryDirectory(prefix="ilc_system_") as tmp:
        fmus = {}
        for name in _MODELS["arm_with_drives"]:
            model = load_builtin_model(name)
            fmus[name] = export_fmu(model, Path(tmp) / f"{model.name}.fmu",
                                    declare_dependencies=True)
        comps = [ComponentSpec("arm", fmus["robot3r"])]
        conns = []
        for j, limit in enumerate(TORQUE_LIMITS, start=1):
            comps.append(ComponentSpec(f"drive{j}", fmus["dc_drive"], {"tau_max": limit}))
            conns += [ConnectionSpec(f"drive{j}.tau", f"arm.tau{j}"),
                      ConnectionSpec(f"arm.qd{j}", f"drive{j}.qd")]
        for j in range(1, 4):
            comps.append(ComponentSpec(f"enc{j}", fmus["encoder"], {"counts": counts}))
            conns.append(ConnectionSpec(f"arm.q{j}", f"enc{j}.q"))
        return write_ssp(path, "arm_with_drives", comps, conns)


def _fingerprint(name: str) -> str:
    """SHA-256 of everything the system is made from (model sources, export sources and
    templates, FMI headers, CasADi version)."""
    from ilc_cosim.model.registry import builtin_model_source

    here = Path(__file__).resolve().parent
    files = [builtin_model_source(m) for m in _MODELS[name]]
    files += [*sorted(here.glob("*.py")), *sorted((here / "templates").glob("*")),
              *sorted((here.parent / "model").glob("*.py")),
              *sorted(codegen.fmi_header_dir().glob("*.h"))]
    h = hashlib.sha256(json.dumps({"system": name, "casadi": metadata.version("casadi")})
                       .encode())
    for f in files:
        if f is not None:
            h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def ensure_system(name: str = "arm_with_drives", *, out_dir: Path | None = None) -> Path:
    """Path of an up-to-date SSP of the built-in system ``name``, built when needed.

    Raises
    ------
    ConfigError
        If ``name`` is not a built-in system.
    BuildError
        If exporting a component fails.
    """
    if name not in BUILTIN_SYSTEMS:
        raise ConfigError(f"unknown built-in system {name!r}; expected one of: "
                          f"{', '.join(BUILTIN_SYSTEMS)}")
    directory = (Path(out_dir) if out_dir is not None else default_fmu_dir()) / "systems"
    path = directory / f"{name}.ssp"
    key_file = directory / f".{name}.key"
    key = _fingerprint(name)
    try:
        if path.is_file() and key_file.read_text().strip() == key:
            return path
    except OSError:
        pass
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BuildError(f"cannot create the system directory {directory}: {exc}") from exc
    build_arm_with_drives(path)
    from ilc_cosim.atomic import atomic_write_text

    atomic_write_text(key_file, key + "\n")
    return path
