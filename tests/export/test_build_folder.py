"""The FMU build folder survives another process's clean-up of stale temporary folders.

A CI run failed with ``ld: cannot open output file /tmp/ilc_fmu_0_p5_ube/fmu/binaries/
linux64/Encoder.so``: the exporter built in ``tempfile.TemporaryDirectory(prefix=
"ilc_fmu_")``, the prefix under which extracted FMUs are owned by a pid
(``ilc_fmu_<pid>_*``), so the random suffix ``0_p5_ube`` read as "owned by pid 0, which is
gone" and a concurrent FMU load (``safe_extract`` -> ``remove_stale_dirs``) deleted the
build in progress. The test replays that exact name."""

from __future__ import annotations

import itertools
import tempfile

import ilc_cosim.export.exporter as exporter
from ilc_cosim.atomic import remove_stale_dirs
from ilc_cosim.model import load_builtin_model


def test_a_concurrent_stale_folder_clean_up_spares_the_build(tmp_path, monkeypatch) -> None:
    # every temporary name of the run has the form of the CI failure's suffix (pid 0 is
    # never alive): the code generator's folder, the build folder, ...
    names = (f"0_p5_{i:03d}" for i in itertools.count())
    monkeypatch.setattr(tempfile, "_get_candidate_names", lambda: names)
    real_compile = exporter.compile_shared_library
    removed = []

    def compile_after_a_clean_up(*args, **kwargs):
        # what another process loading an FMU (or starting an isolated worker) does
        for prefix in ("ilc_fmu_", "ilc_isolated_"):
            removed.extend(remove_stale_dirs(prefix))
        return real_compile(*args, **kwargs)

    monkeypatch.setattr(exporter, "compile_shared_library", compile_after_a_clean_up)
    out = exporter.export_fmu(load_builtin_model("dc_drive"), tmp_path / "Drive.fmu")
    assert out.is_file() and out.stat().st_size > 0
    assert not any("ilc_export_" in p.name for p in removed)
