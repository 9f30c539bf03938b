"""Export a :class:`~ilc_cosim.model.PlantModel` as an FMI 2.0 / 3.0 co-simulation FMU.

:func:`export_fmu` generates the model's C code with CasADi, adds the project's generic
FMI wrapper and ``modelDescription.xml``, compiles a shared library with the system C
compiler and zips everything (sources included) into an ``.fmu``.
:func:`ensure_fmu` keeps built FMUs in a cache directory and rebuilds only when the
generated sources or options change.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path

from ilc_cosim.atomic import owned_temp_prefix
from ilc_cosim.exceptions import BuildError, ConfigError
from ilc_cosim.export import codegen
from ilc_cosim.export.build import compile_shared_library, platform_dir, zip_directory
from ilc_cosim.export.model_description import make_layout, model_description_xml
from ilc_cosim.model.plant_model import PlantModel

__all__ = ["export_fmu", "ensure_fmu", "default_fmu_dir", "fmu_file_name", "build_key"]

#: Inside the FMU: the hash of everything the build depends on.
BUILD_KEY_FILE = "resources/build_key.txt"
_GUID_PLACEHOLDER = "@ILC_GUID@"
_KEY_VERSION = "ilc-cosim-fmu-1"


@dataclass(frozen=True)
class _Sources:
    """Every generated text of one FMU (with the GUID filled in) and its build key."""

    key: str
    guid: str
    files: dict[str, str]  # relative path in the FMU -> text
    compile_units: tuple[str, ...]


def _check_options(fmi_version: int, n_substeps: int) -> None:
    if fmi_version not in (2, 3) or isinstance(fmi_version, bool):
        raise ConfigError(f"fmi_version: expected 2 or 3, got {fmi_version!r}")
    if isinstance(n_substeps, bool) or not isinstance(n_substeps, int) or n_substeps < 1:
        raise ConfigError(f"n_substeps: expected an integer >= 1, got {n_substeps!r}")


def _generate(model: PlantModel, fmi_version: int, n_substeps: int,
              declare_dependencies: bool = False) -> _Sources:
    _check_options(fmi_version, n_substeps)
    layout = make_layout(model)
    functions = codegen.casadi_functions(model)
    casadi_c, casadi_h = codegen.generate_casadi_source(functions)
    wrapper_name = f"fmi{fmi_version}_wrapper.c"
    units = (wrapper_name, codegen.CASADI_SOURCE)
    texts = {
        "sources/" + codegen.CASADI_SOURCE: casadi_c,
        "sources/" + codegen.CASADI_SOURCE[:-2] + ".h": casadi_h,
        "sources/" + wrapper_name: codegen.wrapper_source(fmi_version),
        "sources/ilc_core.h": codegen.core_header(),
        "sources/model_config.h": codegen.model_config_header(
            model, layout, functions, n_substeps, _GUID_PLACEHOLDER
        ),
        "modelDescription.xml": model_description_xml(
            model, layout, fmi_version=fmi_version, n_substeps=n_substeps,
            guid=_GUID_PLACEHOLDER, source_files=units if fmi_version == 2 else (),
            declare_dependencies=declare_dependencies,
        ),
    }
    header_dir = codegen.fmi_header_dir()
    for name in codegen.FMI_HEADERS[fmi_version]:
        texts["sources/" + name] = (header_dir / name).read_text()
    if fmi_version == 3:
        texts["sources/buildDescription.xml"] = _build_description(model.name, units)
    key = build_key(texts, {"fmi_version": fmi_version, "n_substeps": n_substeps})
    guid = "{" + str(uuid.UUID(key[:32])) + "}"
    files = {k: v.replace(_GUID_PLACEHOLDER, guid) for k, v in texts.items()}
    files[BUILD_KEY_FILE] = key + "\n"
    return _Sources(key=key, guid=guid, files=files, compile_units=units)


def _build_description(model_identifier: str, units: tuple[str, ...]) -> str:
    files = "\n".join(f'      <SourceFile name="{u}"/>' for u in units)
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<fmiBuildDescription fmiVersion="3.0">\n'
        f'  <BuildConfiguration modelIdentifier="{model_identifier}">\n'
        '    <SourceFileSet language="C99">\n'
        f"{files}\n"
        "    </SourceFileSet>\n"
        "  </BuildConfiguration>\n"
        "</fmiBuildDescription>\n"
    )


def build_key(texts: dict[str, str], options: dict[str, object]) -> str:
    """SHA-256 (hex) of the generated texts and build options: the FMU cache key."""
    h = hashlib.sha256(_KEY_VERSION.encode())
    h.update(json.dumps(options, sort_keys=True).encode())
    for name in sorted(texts):
        h.update(name.encode() + b"\0" + texts[name].encode() + b"\0")
    return h.hexdigest()


def export_fmu(
    model: PlantModel,
    out_path: str | os.PathLike[str],
    *,
    fmi_version: int = 2,
    n_substeps: int = 1,
    compiler: str | None = None,
    declare_dependencies: bool = False,
) -> Path:
    """Export ``model`` as a co-simulation FMU.

    The FMU steps the model with ``n_substeps`` classical RK4 substeps of
    ``h = dt / n_substeps`` per communication step ``dt`` (s), inputs held, using the
    same CasADi substep function as :class:`~ilc_cosim.plants.CasadiPlant`. Every model
    parameter is a tunable parameter, ``<state>_0`` are the start values, ``n_substeps``
    is an Integer parameter; FMU state get/set/serialise, reset and directional
    derivatives (exact, from CasADi) are supported.

    Parameters
    ----------
    model : PlantModel
        The plant to export; ``model.name`` becomes the model identifier.
    out_path : path-like
        Where to write the ``.fmu`` (written atomically).
    fmi_version : int
        2 (FMI 2.0, binaries in ``binaries/linux64``) or 3 (FMI 3.0,
        ``binaries/x86_64-linux``).
    n_substeps : int
        Default number of RK4 substeps per communication step (>= 1).
    compiler : str or None
        C compiler executable; default ``$CC``, then ``cc``, then ``gcc``.
    declare_dependencies : bool
        Declare the inputs and states each output depends on in ``<ModelStructure>``
        (direct feedthrough, for a system master's algebraic-loop check); off by
        default, which keeps the FMU's bytes unchanged.

    Returns
    -------
    Path
        ``out_path``.

    Raises
    ------
    ConfigError
        If ``fmi_version`` or ``n_substeps`` is invalid.
    BuildError
        If code generation or compilation fails.
    """
    out = Path(out_path)
    src = _generate(model, fmi_version, n_substeps, declare_dependencies)
    # a folder owned by this pid, under a prefix of its own: under "ilc_fmu_" (the prefix
    # of extracted FMUs) a random suffix such as "0_p5_ube" read as the folder of a dead
    # pid 0, and another process loading an FMU deleted the build in progress
    with tempfile.TemporaryDirectory(prefix=owned_temp_prefix("ilc_export_")) as tmp:
        root = Path(tmp) / "fmu"
        for rel, text in src.files.items():
            path = root / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
        lib = root / "binaries" / platform_dir(fmi_version) / f"{model.name}.so"
        compile_shared_library(
            [root / "sources" / u for u in src.compile_units], root / "sources", lib, compiler,
            build_root=root,
        )
        zip_directory(root, out)
    return out


def default_fmu_dir() -> Path:
    """Where :func:`ensure_fmu` keeps FMUs.

    ``$ILC_COSIM_FMU_DIR`` if set; else ``<repo>/fmus`` when the package runs from a
    writable source checkout; else ``$XDG_CACHE_HOME/ilc-cosim/fmus`` (default
    ``~/.cache/ilc-cosim/fmus``).
    """
    env = os.environ.get("ILC_COSIM_FMU_DIR")
    if env:
        return Path(env).expanduser()
    repo = Path(__file__).resolve().parents[3]
    if (
        (repo / "pyproject.toml").is_file()
        and (repo / "src" / "ilc_cosim").is_dir()
        and os.access(repo, os.W_OK)
    ):
        return repo / "fmus"
    cache = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(cache) / "ilc-cosim" / "fmus"


def fmu_file_name(model_name: str, fmi_version: int = 2, n_substeps: int = 1) -> str:
    """File name of a cached FMU: ``Robot3R.fmu``, ``Robot3R_fmi3.fmu``, ``Robot3R_n2.fmu``."""
    stem = model_name
    if fmi_version == 3:
        stem += "_fmi3"
    if n_substeps != 1:
        stem += f"_n{n_substeps}"
    return stem + ".fmu"


def _stored_key(path: Path) -> str | None:
    try:
        with zipfile.ZipFile(path) as zf:
            return zf.read(BUILD_KEY_FILE).decode().strip()
    except (OSError, KeyError, zipfile.BadZipFile):
        return None


def ensure_fmu(
    model_name: str = "robot3r",
    *,
    fmi_version: int = 2,
    n_substeps: int = 1,
    out_dir: Path | None = None,
    compiler: str | None = None,
) -> Path:
    """Path of an up-to-date FMU of a built-in model, building it only when needed.

    The FMU is rebuilt when it is missing or when its stored build key (a hash of the
    generated C source, wrapper source, modelDescription.xml and options) differs from
    the current one.

    Parameters
    ----------
    model_name : str
        A built-in model (see :func:`ilc_cosim.model.builtin_model_names`).
    fmi_version : int
        2 or 3.
    n_substeps : int
        Default RK4 substeps per communication step.
    out_dir : Path or None
        Cache directory; default :func:`default_fmu_dir`.
    compiler : str or None
        C compiler executable (see :func:`export_fmu`).

    Returns
    -------
    Path
        The ``.fmu`` file.
    """
    from ilc_cosim.model import load_builtin_model

    directory = Path(out_dir) if out_dir is not None else default_fmu_dir()
    fingerprint = _fingerprint(model_name, fmi_version, n_substeps)
    known = _read_sidecar(directory, model_name, fmi_version, n_substeps)
    if fingerprint and known and known.get("fingerprint") == fingerprint:
        path = directory / known["file"]
        if path.is_file() and _stored_key(path) == known["key"]:
            return path  # nothing it is made from changed: no model build, no codegen
    model = load_builtin_model(model_name)
    path = directory / fmu_file_name(model.name, fmi_version, n_substeps)
    key = _generate(model, fmi_version, n_substeps).key
    if not (path.is_file() and _stored_key(path) == key):
        try:
            directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BuildError(f"cannot create the FMU directory {directory}: {exc}") from exc
        export_fmu(model, path, fmi_version=fmi_version, n_substeps=n_substeps,
                   compiler=compiler)
    if fingerprint:
        _write_sidecar(directory, model_name, fmi_version, n_substeps,
                       {"fingerprint": fingerprint, "key": key, "file": path.name})
    return path


def _fingerprint(model_name: str, fmi_version: int, n_substeps: int) -> str | None:
    """SHA-256 of everything the generated sources are made from: the model's source
    file, the model, export and template sources of ilc-cosim, the FMI headers, the
    CasADi version and the options. Equal fingerprints give equal build keys, so
    :func:`ensure_fmu` need not build the model to know its FMU is current."""
    from importlib import metadata

    from ilc_cosim.model.registry import builtin_model_source

    source = builtin_model_source(model_name)
    if source is None or not source.is_file():
        return None
    here = Path(__file__).resolve().parent
    files = [source, *sorted(here.glob("*.py")), *sorted((here / "templates").glob("*")),
             *sorted((here.parent / "model").glob("*.py")),
             *sorted(codegen.fmi_header_dir().glob("*.h"))]
    h = hashlib.sha256(_KEY_VERSION.encode())
    h.update(json.dumps({"model": model_name.lower(), "fmi_version": fmi_version,
                         "n_substeps": n_substeps,
                         "casadi": metadata.version("casadi")}, sort_keys=True).encode())
    for f in files:
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def _sidecar(directory: Path, model_name: str, fmi_version: int, n_substeps: int) -> Path:
    return directory / ".build" / f"{model_name.lower()}-fmi{fmi_version}-n{n_substeps}.json"


def _read_sidecar(directory: Path, *args) -> dict | None:
    try:
        data = json.loads(_sidecar(directory, *args).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and {"fingerprint", "key", "file"} <= set(data) \
        else None


def _write_sidecar(directory: Path, model_name: str, fmi_version: int, n_substeps: int,
                   data: dict) -> None:
    from ilc_cosim.atomic import atomic_write_text

    try:
        atomic_write_text(_sidecar(directory, model_name, fmi_version, n_substeps),
                          json.dumps(data) + "\n")
    except OSError:  # a read-only FMU directory: the check stays the slow one
        pass


