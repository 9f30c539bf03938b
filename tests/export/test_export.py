"""The exported Robot3R FMU: validation, archive layout, build cache."""

from __future__ import annotations

import zipfile
from pathlib import Path

import fmpy
import pytest
from fmpy.validation import validate_fmu

from ilc_cosim.exceptions import ConfigError
from ilc_cosim.export import ensure_fmu, export_fmu, fmu_file_name
from ilc_cosim.export.exporter import BUILD_KEY_FILE
from ilc_cosim.model import load_builtin_model


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_validation_reports_no_problems(build_robot3r_fmu, fmi_version):
    assert validate_fmu(str(build_robot3r_fmu(fmi_version))) == []


@pytest.mark.parametrize(
    ("fmi_version", "binary", "build_file"),
    [(2, "binaries/linux64/Robot3R.so", None),
     (3, "binaries/x86_64-linux/Robot3R.so", "sources/buildDescription.xml")],
)
def test_archive_layout(build_robot3r_fmu, fmi_version, binary, build_file):
    path = build_robot3r_fmu(fmi_version)
    names = set(zipfile.ZipFile(path).namelist())
    assert binary in names
    assert {"modelDescription.xml", "sources/model_casadi.c", "sources/ilc_core.h",
            f"sources/fmi{fmi_version}_wrapper.c", f"sources/fmi{fmi_version}Functions.h",
            BUILD_KEY_FILE} <= names
    xml = zipfile.ZipFile(path).read("modelDescription.xml").decode()
    if build_file:
        assert build_file in names
        assert 'canGetAndSetFMUState="true"' in xml
        assert 'providesDirectionalDerivatives="true"' in xml
    if fmi_version == 2:
        assert 'canGetAndSetFMUstate="true"' in xml
        assert 'providesDirectionalDerivative="true"' in xml
        assert '<File name="fmi2_wrapper.c"/>' in xml and '<File name="model_casadi.c"/>' in xml


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_variables(build_robot3r_fmu, fmi_version):
    md = fmpy.read_model_description(str(build_robot3r_fmu(fmi_version)))
    model = load_builtin_model("robot3r")
    by_name = {v.name: v for v in md.modelVariables}
    for p in model.parameters:
        v = by_name[p.name]
        assert (v.causality, v.variability) == ("parameter", "tunable")
        assert float(v.start) == p.default
        assert (v.unit or "") == p.unit
    nsub = by_name["n_substeps"]
    assert nsub.type in ("Integer", "Int32") and int(nsub.start) == 1
    for s in model.state_names:
        assert by_name[f"{s}_0"].variability == "fixed"
        assert by_name[f"der({s})"].derivative is by_name[s]
    for u in model.input_names:
        assert by_name[u].causality == "input" and float(by_name[u].start) == 0.0
    assert [o.variable.name for o in md.outputs] == list(model.output_names)
    assert len(md.derivatives) == model.nx


def test_n_substeps_default_is_written(build_robot3r_fmu):
    md = fmpy.read_model_description(str(build_robot3r_fmu(2, 2)))
    assert int(next(v for v in md.modelVariables if v.name == "n_substeps").start) == 2


def test_bad_options_raise_config_error(tmp_path):
    model = load_builtin_model("robot3r")
    with pytest.raises(ConfigError, match="fmi_version"):
        export_fmu(model, tmp_path / "x.fmu", fmi_version=1)
    with pytest.raises(ConfigError, match="n_substeps"):
        export_fmu(model, tmp_path / "x.fmu", n_substeps=0)
    assert not (tmp_path / "x.fmu").exists()


def test_ensure_fmu_builds_once_and_rebuilds_when_stale(tmp_path: Path):
    path = ensure_fmu("robot3r", out_dir=tmp_path)
    assert path == tmp_path / fmu_file_name("Robot3R") == tmp_path / "Robot3R.fmu"
    stamp = path.stat().st_mtime_ns
    assert ensure_fmu("robot3r", out_dir=tmp_path).stat().st_mtime_ns == stamp
    # a stale key (e.g. from an older generator) forces a rebuild
    with zipfile.ZipFile(path) as zf:
        entries = {n: zf.read(n) for n in zf.namelist()}
    entries[BUILD_KEY_FILE] = b"stale\n"
    with zipfile.ZipFile(path, "w") as zf:
        for n, data in entries.items():
            zf.writestr(n, data)
    stale = path.stat().st_mtime_ns
    rebuilt = ensure_fmu("robot3r", out_dir=tmp_path)
    assert rebuilt.stat().st_mtime_ns != stale
    assert zipfile.ZipFile(rebuilt).read(BUILD_KEY_FILE) != b"stale\n"
    assert validate_fmu(str(rebuilt)) == []
    assert not list(tmp_path.glob("*.tmp"))
    assert rebuilt.stat().st_mode & 0o044  # readable by others (not mkstemp's 0600)


def test_fmu_file_names():
    assert fmu_file_name("Robot3R", 3) == "Robot3R_fmi3.fmu"
    assert fmu_file_name("Robot3R", 2, 4) == "Robot3R_n4.fmu"
