"""Sweeps: spec errors, reproducible sampling, resume, divergence, local pool vs Dask."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from ilc_cosim.exceptions import ConfigError
from ilc_cosim.report.sweep_section import sweep_document
from ilc_cosim.sweep import (
    NoisyPlant,
    build_plan,
    load_points,
    load_sweep,
    parse_sweep,
    run_point,
    run_sweep,
)

HEADER = """
base = "paper-literal"
name = "t"
seed = {seed}
tolerance = 0.05
[override]
iterations = 3
trial = {{ duration = 0.5 }}
"""

GRID = """
[[vary]]
kind = "grid"
target = "law"
law = "pd"
param = "kp"
joint = 1
values = [300.0, 500.0]

[[vary]]
kind = "grid"
target = "plant"
param = "m_pl"
values = [0.0, 2.0]
"""

RANDOM = """
[[vary]]
kind = "lhs"
target = "mismatch"
param = "m2"
relative = 0.2
n = 3

[[vary]]
kind = "random"
target = "start"
param = "q2"
distribution = "normal"
std = 0.01
n = 3

[[vary]]
kind = "random"
target = "noise"
param = "q1"
low = 1e-5
high = 1e-4
n = 3
"""


def write(tmp_path: Path, body: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(body, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory: pytest.TempPathFactory, build_robot3r_fmu) -> Path:
    """A private FMU cache (never the repository's ``fmus/``), holding the session's FMU;
    worker processes inherit ``ILC_COSIM_FMU_DIR`` and find it there."""
    import shutil

    from ilc_cosim.export import fmu_file_name

    root = tmp_path_factory.mktemp("sweep_fmus")
    shutil.copy(build_robot3r_fmu(2, 1), root / fmu_file_name("Robot3R", 2, 1))
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("ILC_COSIM_FMU_DIR", str(root))
        yield root


def _strip(rec: dict) -> dict:
    return {k: v for k, v in rec.items() if k not in ("elapsed", "worker_pid")}


def _assert_same(a: list[dict], b: list[dict]) -> None:
    assert [p["index"] for p in a] == [p["index"] for p in b]
    for pa, pb in zip(a, b, strict=True):
        assert pa["status"] == pb["status"] and pa["values"] == pb["values"]
        for law, la in pa["laws"].items():
            lb = pb["laws"][law]
            assert la["status"] == lb["status"] and la["iterations"] == lb["iterations"]
            np.testing.assert_allclose(la["curve"], lb["curve"], rtol=1e-12, atol=0)
            for s, v in la["final_max_abs_error"].items():
                assert abs(v - lb["final_max_abs_error"][s]) <= 1e-12 * max(1.0, abs(v))


# -- spec errors ---------------------------------------------------------------------

@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        ("\n[[vary]]\nkind = 'grid'\ntarget = 'law'\nlaw = 'pd'\nparam = 'kp'\n"
         "values = [1.0]\ncolour = 3\n", "'colour'"),
        ("\n[[vary]]\nkind = 'grid'\ntarget = 'law'\nlaw = 'nope'\nparam = 'kp'\n"
         "values = [1.0]\n", "law"),
        ("\n[[vary]]\nkind = 'grid'\ntarget = 'law'\nlaw = 'pd'\nparam = 'a_p'\n"
         "values = [1.0]\n", "param"),
        ("\n[[vary]]\nkind = 'grid'\ntarget = 'plant'\nparam = 'mass9'\nvalues = [1.0]\n",
         "param"),
        ("\n[[vary]]\nkind = 'grid'\ntarget = 'law'\nlaw = 'pd'\nparam = 'kp'\n"
         "values = 'big'\n", "values"),
        ("\n[[vary]]\nkind = 'random'\ntarget = 'plant'\nparam = 'm_pl'\nn = 'two'\n", "n"),
        ("\n[[vary]]\nkind = 'sobol'\ntarget = 'plant'\nparam = 'm_pl'\n", "kind"),
        ("\nbogus = 1\n", "'bogus'"),
    ],
)
def test_bad_sweep_toml_names_key_and_file(tmp_path: Path, extra: str, needle: str) -> None:
    body = HEADER.format(seed=1)
    if extra.startswith("\nbogus"):
        body = extra + body
    else:
        body += extra
    path = write(tmp_path, body)
    with pytest.raises(ConfigError) as info:
        build_plan(load_sweep(path))
    msg = str(info.value)
    assert str(path) in msg and needle in msg


def test_bad_override_and_missing_base_file(tmp_path: Path) -> None:
    path = write(tmp_path, HEADER.format(seed=1).replace("iterations = 3", "iterations = 'x'"))
    with pytest.raises(ConfigError, match=r"s\.toml.*iterations"):
        build_plan(load_sweep(path))
    with pytest.raises(ConfigError, match="base"):
        build_plan(parse_sweep({"base": "nowhere.toml"}, str(tmp_path / "x.toml")))


# -- sampling and seeds --------------------------------------------------------------

def test_points_grid_times_samples_and_seeds(tmp_path: Path) -> None:
    plan = build_plan(load_sweep(write(tmp_path, HEADER.format(seed=3) + GRID + RANDOM)))
    assert len(plan.points) == 2 * 2 * 3
    p = plan.points[5]  # grid combo 1 (kp 300, m_pl 2), sample 2
    assert p["values"]["pd.kp[1]"] == 300.0 and p["values"]["plant.m_pl"] == 2.0
    assert p["experiment"]["laws"][0]["kp"] == [300.0, 200.0, 50.0]
    assert p["nominal_parameters"]["m_pl"] == 2.0 and p["plant_parameters"]["m_pl"] == 2.0
    # mismatch: the simulated plant changes, the nominal record does not
    assert p["nominal_parameters"]["m2"] == 3.0
    assert p["plant_parameters"]["m2"] == p["values"]["mismatch.m2"] != 3.0
    assert p["experiment"]["plant"]["start"]["q2"] == p["start_offsets"]["q2"]
    assert p["seed"] == {"entropy": 3, "spawn_key": [1, 5]}
    # common random numbers: every grid combination sees the same samples
    m2 = [q["values"]["mismatch.m2"] for q in plan.points]
    assert m2[0:3] == m2[3:6] == m2[9:12]
    # Latin hypercube: one sample in each third of the +-20 % range
    strata = sorted(int((v / 3.0 - 0.8) / 0.4 * 3) for v in m2[:3])
    assert strata == [0, 1, 2]


def test_same_seed_same_samples_other_seed_differs(tmp_path: Path) -> None:
    a = build_plan(load_sweep(write(tmp_path, HEADER.format(seed=11) + RANDOM, "a.toml")))
    b = build_plan(load_sweep(write(tmp_path, HEADER.format(seed=11) + RANDOM, "b.toml")))
    c = build_plan(load_sweep(write(tmp_path, HEADER.format(seed=12) + RANDOM, "c.toml")))
    assert [p["values"] for p in a.points] == [p["values"] for p in b.points]
    assert a.spec_hash == b.spec_hash != c.spec_hash
    assert [p["values"] for p in a.points] != [p["values"] for p in c.points]


def test_noisy_plant_is_seeded() -> None:
    class Const:
        input_names = ("u",)
        output_names = ("a", "b")
        velocity_of: dict = {}

        def read(self, out):
            out[:] = (1.0, 2.0)

        def reset(self):
            pass

    def reads(seed):
        p = NoisyPlant(Const(), {"a": 0.5}, np.random.SeedSequence(seed))
        out = np.empty((50, 2))
        for row in out:
            p.read(row)
        return out

    x, y, z = reads(1), reads(1), reads(2)
    np.testing.assert_array_equal(x, y)
    assert not np.array_equal(x, z)
    np.testing.assert_array_equal(x[:, 1], 2.0)
    assert 0.3 < np.std(x[:, 0]) < 0.7
    with pytest.raises(ConfigError, match="output"):
        NoisyPlant(Const(), {"c": 0.1}, 0)


# -- running -------------------------------------------------------------------------

def test_random_sweep_reproducible_and_point_rerun_alone(tmp_path: Path, fmu_dir) -> None:
    body = HEADER.format(seed=5) + RANDOM
    one = run_sweep(write(tmp_path, body, "a.toml"), out_dir=tmp_path / "a",
                    executor="serial", quiet=True)
    two = run_sweep(write(tmp_path, body, "b.toml"), out_dir=tmp_path / "b",
                    executor="serial", quiet=True)
    assert one.count("ok") == 3
    _assert_same(list(one.points), list(two.points))
    other = run_sweep(write(tmp_path, HEADER.format(seed=6) + RANDOM, "c.toml"),
                      out_dir=tmp_path / "c", executor="serial", quiet=True)
    assert other.points[0]["laws"]["pd"]["curve"] != one.points[0]["laws"]["pd"]["curve"]
    # a stored point reruns alone from its own file
    stored = json.loads((tmp_path / "a" / "points" / "1.json").read_text())
    _assert_same([run_point(stored["point"])], [stored])


def test_diverging_point_recorded_and_sweep_continues(tmp_path: Path, fmu_dir) -> None:
    body = HEADER.format(seed=1) + """
[[vary]]
kind = "grid"
target = "law"
law = "pd"
param = "kd"
values = [1e9, 80.0, -1.0]
"""
    res = run_sweep(write(tmp_path, body), out_dir=tmp_path / "out", executor="serial",
                    quiet=True)
    status = [p["status"] for p in res.points]
    assert status == ["diverged", "ok", "failed"], [p["reason"] for p in res.points]
    assert "pd" in res.points[0]["reason"]
    assert res.points[0]["laws"]["pd"]["status"] == "diverged"
    assert res.points[0]["laws"]["self_learning"]["status"] != "diverged"
    assert "kd" in res.points[2]["reason"]
    doc = sweep_document(tmp_path / "out")
    assert doc.table("sweep-outcome").rows[0][2:5] == ("1", "1", "1")  # ok, diverged, failed
    assert {f.key for f in doc.figures} == {"final_error", "iterations_to_tolerance",
                                            "win_map"}


def test_resume_computes_only_missing_and_refuses_other_spec(tmp_path: Path, fmu_dir) -> None:
    path = write(tmp_path, HEADER.format(seed=1) + GRID)
    out = tmp_path / "out"
    first = run_sweep(path, out_dir=out, executor="serial", quiet=True)
    assert first.computed == (0, 1, 2, 3)
    mtimes = {p: p.stat().st_mtime_ns for p in (out / "points").glob("*.json")}
    (out / "points" / "1.json").unlink()
    (out / "points" / "3.json").unlink()
    again = run_sweep(path, out_dir=out, executor="serial", quiet=True)
    assert again.computed == (1, 3)
    for p, t in mtimes.items():
        if p.name in ("0.json", "2.json"):
            assert p.stat().st_mtime_ns == t
    assert json.loads((out / "index.json").read_text())["done"] == [0, 1, 2, 3]
    assert run_sweep(path, out_dir=out, executor="serial", quiet=True).computed == ()
    with pytest.raises(ConfigError, match="different sweep"):
        run_sweep(write(tmp_path, HEADER.format(seed=2) + GRID, "o.toml"), out_dir=out,
                  executor="serial", quiet=True)


def test_local_pool_and_dask_cluster_match_serial(tmp_path: Path, fmu_dir) -> None:
    pytest.importorskip("distributed")
    path = write(tmp_path, HEADER.format(seed=1) + GRID)
    serial = run_sweep(path, out_dir=tmp_path / "serial", executor="serial", quiet=True)
    pool = run_sweep(path, out_dir=tmp_path / "pool", executor="local", workers=2,
                     quiet=True)
    dask = run_sweep(path, out_dir=tmp_path / "dask", executor="dask", workers=2, quiet=True)
    assert serial.count("ok") == 4
    _assert_same(list(serial.points), list(pool.points))
    _assert_same(list(serial.points), list(dask.points))
    pids = {p["worker_pid"] for p in dask.points}
    assert os.getpid() not in pids
    assert len(load_points(tmp_path / "dask")) == 4


def test_cli_entry(tmp_path: Path, fmu_dir, capsys) -> None:
    path = write(tmp_path, HEADER.format(seed=1) + GRID.split("[[vary]]")[0] + """
[[vary]]
kind = "grid"
target = "plant"
param = "m_pl"
values = [1.0]
""")
    from ilc_cosim.cli import main

    assert main(["sweep", str(path), "--executor", "serial", "--out", str(tmp_path / "o"),
                 "--quiet"]) == 0
    assert "1 of 1 points" in capsys.readouterr().out
    html = (tmp_path / "o" / "report.html").read_text()
    assert "Sweep outcome" in html and "data:image/png;base64," in html
    assert (tmp_path / "o" / "report.pdf").stat().st_size > 1000
    # `report SWEEP_DIR --out X` writes X and leaves the sweep's own report alone
    before = (tmp_path / "o" / "report.html").stat().st_mtime_ns
    assert main(["report", str(tmp_path / "o"), "--out", str(tmp_path / "rep"),
                 "--format", "html"]) == 0
    assert "Sweep outcome" in (tmp_path / "rep" / "report.html").read_text()
    assert (tmp_path / "rep" / "final_error.png").stat().st_size > 1000
    assert (tmp_path / "o" / "report.html").stat().st_mtime_ns == before
    # the one overwrite rule: a second report into X needs --overwrite
    assert main(["report", str(tmp_path / "o"), "--out", str(tmp_path / "rep"),
                 "--format", "html"]) == 2
    assert "--overwrite" in capsys.readouterr().err
    bad = write(tmp_path, "base = 3\n", "bad.toml")
    assert main(["sweep", str(bad), "--out", str(tmp_path / "b"), "--quiet"]) == 2
    assert "bad.toml" in capsys.readouterr().err
