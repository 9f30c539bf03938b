"""Hostile FMU archives and model descriptions are refused before anything is extracted
or loaded, with an FmuError naming the file."""

from __future__ import annotations

import stat
import tempfile
import zipfile
from pathlib import Path

import pytest
from fmu_testing import zip_fmu
from reliability_helpers import misbehave_experiment
from tomli_w_fallback import dumps

from ilc_cosim.cli import main
from ilc_cosim.exceptions import FmuError
from ilc_cosim.plants import FmuPlant, archive
from ilc_cosim.plants.archive import ArchiveLimits, check_model_description, safe_extract


def _extracted() -> set[str]:
    return {p.name for p in Path(tempfile.gettempdir()).iterdir()
            if p.name.startswith("ilc_fmu_")}


def _with_member(parts, tmp_path: Path, name: str, data: bytes = b"x", **kw) -> Path:
    out = tmp_path / "Hostile.fmu"
    zip_fmu({"modelDescription.xml": parts["md"].encode(), parts["binary"]: parts["lib"]}, out)
    with zipfile.ZipFile(out, "a") as zf:
        info = zipfile.ZipInfo(name)
        for k, v in kw.items():
            setattr(info, k, v)
        zf.writestr(info, data)
    return out


def _open(path: Path, **kw) -> FmuPlant:
    return FmuPlant(path, inputs=["u"], outputs=["y"], **kw)


@pytest.mark.parametrize(
    ("member", "message"),
    [("../../escaped.txt", "contains '..'"),
     ("resources/../../escaped.txt", "contains '..'"),
     ("/tmp/ilc_escaped_abs.txt", "absolute path"),
     ("C:/escaped.txt", "absolute path"),
     ("/".join(["d"] * 40) + "/deep.txt", "nested 41 levels")],
    ids=["dotdot", "inner-dotdot", "absolute", "drive", "deep"],
)
def test_bad_member_paths_are_refused_before_extraction(
    misbehave_parts, tmp_path, member, message
) -> None:
    fmu = _with_member(misbehave_parts, tmp_path, member)
    before = _extracted()
    with pytest.raises(FmuError, match=message) as exc:
        _open(fmu)
    assert "Hostile.fmu" in str(exc.value)
    assert _extracted() == before
    assert not (tmp_path.parent / "escaped.txt").exists()
    assert not Path("/tmp/ilc_escaped_abs.txt").exists()


def test_symlink_member_is_refused(misbehave_parts, tmp_path) -> None:
    fmu = _with_member(misbehave_parts, tmp_path, "resources/link", b"/etc/passwd",
                       external_attr=(stat.S_IFLNK | 0o777) << 16)
    with pytest.raises(FmuError, match=r"Hostile\.fmu.*symbolic link"):
        _open(fmu)


@pytest.mark.filterwarnings("ignore:Duplicate name")
def test_duplicate_member_is_refused(misbehave_parts, tmp_path) -> None:
    fmu = _with_member(misbehave_parts, tmp_path, "modelDescription.xml", b"<x/>")
    with pytest.raises(FmuError, match="occurs twice"):
        _open(fmu)


def test_too_many_members(misbehave_parts, tmp_path) -> None:
    p = misbehave_parts
    files = {"modelDescription.xml": p["md"].encode(), p["binary"]: p["lib"]}
    files.update({f"resources/{i}": b"" for i in range(archive.MAX_MEMBERS)})
    fmu = zip_fmu(files, tmp_path / "Many.fmu")
    with pytest.raises(FmuError, match=r"Many\.fmu: the archive has 10002 members; the limit"):
        _open(fmu)


def test_zip_bomb_ratio_is_refused(misbehave_parts, tmp_path) -> None:
    fmu = _with_member(misbehave_parts, tmp_path, "resources/zeros", b"\0" * 20_000_000,
                       compress_type=zipfile.ZIP_DEFLATED)
    with pytest.raises(FmuError, match=r"compression ratio of \d+:1.*zip bomb"):
        _open(fmu)


def test_total_size_limit_is_configurable(misbehave_fmu) -> None:
    assert archive.MAX_TOTAL_SIZE == 2 * 1024**3
    with pytest.raises(FmuError, match="expands to more than 1000 bytes"):
        _open(misbehave_fmu, limits=ArchiveLimits(max_total_size=1000))
    with _open(misbehave_fmu) as plant:  # the default limits let a normal FMU through
        assert plant.model_name == "Misbehave"


def _with_md(parts, tmp_path: Path, md: bytes, compress=zipfile.ZIP_DEFLATED) -> Path:
    out = tmp_path / "BadMd.fmu"
    with zipfile.ZipFile(out, "w", compress) as zf:
        zf.writestr("modelDescription.xml", md)
        zf.write(parts["lib"], parts["binary"])
    return out


def test_malformed_xml_says_so(misbehave_parts, tmp_path) -> None:
    fmu = _with_md(misbehave_parts, tmp_path, b"<fmiModelDescription fmiVersion='2.0'><oops>")
    with pytest.raises(FmuError, match=r"BadMd\.fmu: modelDescription\.xml is not well-formed"):
        _open(fmu)


def test_entity_expansion_is_refused(misbehave_parts, tmp_path) -> None:
    bomb = (b'<?xml version="1.0"?><!DOCTYPE lolz [<!ENTITY lol "lol">'
            b'<!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">]>'
            b'<fmiModelDescription fmiVersion="2.0">&lol2;</fmiModelDescription>')
    with pytest.raises(FmuError, match="DTD or entities"):
        _open(_with_md(misbehave_parts, tmp_path, bomb))


def test_oversized_model_description_is_refused(misbehave_parts, tmp_path) -> None:
    md = misbehave_parts["md"].encode()
    big = md.replace(b"<ModelVariables>", b"<!--" + b" " * archive.MAX_MODEL_DESCRIPTION_SIZE
                     + b"--><ModelVariables>")
    fmu = _with_md(misbehave_parts, tmp_path, big, compress=zipfile.ZIP_STORED)
    with pytest.raises(FmuError, match=r"modelDescription\.xml is \d+ bytes; the limit is 5\d{7}"):
        _open(fmu)


def test_absurd_variable_count_is_refused(misbehave_parts, tmp_path) -> None:
    xml = (b'<fmiModelDescription fmiVersion="2.0"><ModelVariables>'
           + b"<v/>" * (archive.MAX_VARIABLES + 1) + b"</ModelVariables></fmiModelDescription>")
    with pytest.raises(FmuError, match="declares 1000001 variables; the limit is 1000000"):
        check_model_description(xml, "X.fmu")
    with pytest.raises(FmuError, match=r"BadMd\.fmu: .*declares 6 variables; the limit is 5"):
        _open(_with_md(misbehave_parts, tmp_path, misbehave_parts["md"].encode()),
              limits=ArchiveLimits(max_variables=5))


@pytest.mark.parametrize(
    "variables",
    ['<Float64 name="A" valueReference="1"><Dimension start="1000"/>'
     '<Dimension start="1001"/></Float64>',
     '<UInt64 name="n" valueReference="7" causality="structuralParameter" start="99999999"/>'
     '<Float64 name="A" valueReference="1"><Dimension valueReference="7"/></Float64>'],
    ids=["start", "structural-parameter"],
)
def test_fmi3_absurd_array_size_is_refused(variables) -> None:
    xml = (f'<fmiModelDescription fmiVersion="3.0"><ModelVariables>{variables}'
           "</ModelVariables></fmiModelDescription>").encode()
    with pytest.raises(FmuError, match=r"X\.fmu: variable 'A' declares an array of more than"):
        check_model_description(xml, "X.fmu")


def test_safe_extract_writes_only_inside_and_cleans_up_on_refusal(misbehave_fmu, tmp_path):
    dest = safe_extract(misbehave_fmu)
    try:
        files = sorted(str(p.relative_to(dest)) for p in dest.rglob("*") if p.is_file())
        assert files[0].startswith("binaries/") and files[-1] == "modelDescription.xml"
    finally:
        import shutil

        shutil.rmtree(dest)
    before = _extracted()
    with pytest.raises(FmuError):
        safe_extract(misbehave_fmu, ArchiveLimits(max_members=1))
    assert _extracted() == before


# -- round 2: encrypted / unsupported members, split bombs --------------------------------
def _patch_member(path: Path, name: str, *, flag: int = 0, method: int | None = None) -> None:
    """Set ``flag`` bits and/or the compression ``method`` of member ``name`` by hand, in
    its local header and its central-directory entry (zipfile refuses to write them)."""
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as zf:
        local = zf.getinfo(name).header_offset
    central = data.index(b"PK\x01\x02")  # the first central-directory entry
    entries = []
    while central >= 0:
        n = int.from_bytes(data[central + 28:central + 30], "little")
        entries.append((central, bytes(data[central + 46:central + 46 + n]).decode()))
        central = data.find(b"PK\x01\x02", central + 46 + n)
    (c_off,) = [off for off, member in entries if member == name]
    for flag_at, method_at in ((local + 6, local + 8), (c_off + 8, c_off + 10)):
        bits = int.from_bytes(data[flag_at:flag_at + 2], "little") | flag
        data[flag_at:flag_at + 2] = bits.to_bytes(2, "little")
        if method is not None:
            data[method_at:method_at + 2] = method.to_bytes(2, "little")
    path.write_bytes(bytes(data))


_TARGETS = {"md": "modelDescription.xml", "resource": "resources/data.txt", "binary": None}


def _hostile_member_fmu(parts, tmp_path: Path, target: str, kind: str) -> tuple[Path, str]:
    out = tmp_path / "Hostile.fmu"
    name = _TARGETS[target] or parts["binary"]
    with zipfile.ZipFile(out, "w", zipfile.ZIP_STORED) as zf:
        zf.writestr("modelDescription.xml", parts["md"].encode())
        zf.write(parts["lib"], parts["binary"])
        zf.writestr("resources/data.txt", b"some resource")
    if kind == "encrypted":
        _patch_member(out, name, flag=0x1)
    else:
        _patch_member(out, name, method=99)  # 99: AES (WinZip), which zipfile cannot read
    return out, name


@pytest.mark.parametrize("kind", ["encrypted", "method99"])
@pytest.mark.parametrize("target", list(_TARGETS))
def test_encrypted_or_unsupported_member_is_refused_by_name(
    misbehave_parts, tmp_path, target, kind
) -> None:
    fmu, name = _hostile_member_fmu(misbehave_parts, tmp_path, target, kind)
    before = _extracted()
    expected = "is encrypted" if kind == "encrypted" else "compression method 99"
    with pytest.raises(FmuError, match=rf"Hostile\.fmu: archive member '{name}' .*{expected}"):
        _open(fmu)
    assert _extracted() == before


@pytest.mark.parametrize("isolated", [False, True], ids=["in-process", "isolated"])
def test_cli_refuses_an_encrypted_member_in_one_line(
    misbehave_parts, tmp_path, capsys, isolated
) -> None:
    fmu, name = _hostile_member_fmu(misbehave_parts, tmp_path, "binary", "encrypted")
    toml = tmp_path / "x.toml"
    toml.write_text(dumps(misbehave_experiment(fmu, isolated=isolated)))
    code = main(["run", str(toml), "--out", str(tmp_path / "run"), "--no-report", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and name in lines[0] and "encrypted" in lines[0], err
    assert "Traceback" not in err and "ZipInfo" not in err
    assert not (tmp_path / "run").exists()


def test_split_zip_bomb_is_refused_by_the_whole_archive_ratio(misbehave_parts, tmp_path):
    # 300 members of 1 MiB of zeros: each exactly at the per-member threshold (exempt from
    # the per-member ratio), 300 MiB in total (under MAX_TOTAL_SIZE), ~0.3 MB of archive
    p = misbehave_parts
    files = {"modelDescription.xml": p["md"].encode(), p["binary"]: p["lib"]}
    zeros = bytes(archive.RATIO_MIN_SIZE)
    files.update({f"resources/part{i:04d}": zeros for i in range(300)})
    fmu = zip_fmu(files, tmp_path / "Split.fmu")
    before = _extracted()
    with pytest.raises(FmuError, match=r"Split\.fmu: the archive expands from \d+ to 314\d+ "
                                       r"bytes, a ratio of \d+:1 over all 302 members"):
        _open(fmu)
    assert _extracted() == before


def test_whole_archive_ratio_lets_the_real_fmus_through(misbehave_fmu, build_robot3r_fmu):
    for fmu in (misbehave_fmu, build_robot3r_fmu()):
        total = sum(i.file_size for i, _ in archive.check_archive(fmu))
        # the real FMUs compress 2-10:1, far from MAX_RATIO
        assert total / fmu.stat().st_size < archive.MAX_RATIO / 10
