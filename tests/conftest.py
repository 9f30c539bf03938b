"""Shared pytest fixtures, and the rule that tests never write into the checkout.

* Built FMUs of the built-in model go to a session-scoped temporary folder:
  ``ILC_COSIM_FMU_DIR`` is set before any test runs (worker processes inherit it), unless
  the caller set it; ``ensure_fmu`` would otherwise cache them in the checkout's
  ``fmus/``.
* Hypothesis keeps its example database and caches in the system temporary folder,
  not in ``.hypothesis/`` of the working directory.
* At the end of the session, ``git status --porcelain --ignored`` is compared with its
  state at the start: a new untracked or ignored file or folder, or an ignored file that
  was rewritten, fails the run and is named. Python's and pytest's own caches
  (``__pycache__``, ``.pytest_cache``) are not counted, nor are edits of tracked files
  (someone may be editing while the suite runs), nor the folder the caller named in
  ``ILC_COSIM_CACHE`` (``.ci/run`` keeps the compile cache in ``.ci-cache/``: a write
  asked for).
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

import pytest
from checkout_guard import checkout_state, checkout_writes
from fmu_testing import binary_member, compile_fmu_library, zip_fmu
from hypothesis import settings
from hypothesis.configuration import set_hypothesis_home_dir

THIRDPARTY = Path(__file__).parent / "data" / "thirdparty"
REPO = Path(__file__).resolve().parents[1]

# Hypothesis' example database and caches (default: .hypothesis/ in the working folder)
set_hypothesis_home_dir(Path(tempfile.gettempdir()) / "ilc-cosim-hypothesis")

# The same examples in every run of the suite (CI judges a commit, not a draw of the
# random generator); ILC_HYPOTHESIS=explore draws new ones, to look for new bugs (how the
# surrogate-pair and empty-constant bugs of the TOML writer were found)
settings.register_profile("suite", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile("explore" if os.environ.get("ILC_HYPOTHESIS") == "explore" else "suite")


def pytest_configure(config: pytest.Config) -> None:
    if "ILC_COSIM_FMU_DIR" not in os.environ:
        folder = tempfile.mkdtemp(prefix="ilc_test_fmus_")
        os.environ["ILC_COSIM_FMU_DIR"] = folder
        config._ilc_fmu_dir = folder  # type: ignore[attr-defined]
    config._ilc_checkout = checkout_state()  # type: ignore[attr-defined]


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    config = session.config
    folder = getattr(config, "_ilc_fmu_dir", None)
    if folder is not None:
        shutil.rmtree(folder, ignore_errors=True)
        os.environ.pop("ILC_COSIM_FMU_DIR", None)
    before = getattr(config, "_ilc_checkout", None)
    after = checkout_state() if before is not None else None
    if before is None or after is None:
        return
    written = checkout_writes(before, after)
    if written:
        reporter = config.pluginmanager.get_plugin("terminalreporter")
        text = ("tests wrote into the checkout (git status --porcelain --ignored):\n  "
                + "\n  ".join(written))
        if reporter is not None:
            reporter.write_line(text, red=True)
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


@pytest.fixture(scope="session")
def build_robot3r_fmu(tmp_path_factory: pytest.TempPathFactory) -> Callable[..., Path]:
    """Factory ``(fmi_version=2, n_substeps=1) -> Path`` of a Robot3R FMU, built once per
    session into a temporary directory (never the repository's ``fmus/``)."""
    from ilc_cosim.export import export_fmu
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


@pytest.fixture(scope="session")
def thirdparty_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The MassSpring FMU (``"ok"``) and variants: ``"me_only"``, ``"fmi1"``,
    ``"no_md"`` (zip without modelDescription.xml) and ``"not_zip"``."""
    root = tmp_path_factory.mktemp("thirdparty")
    lib = compile_fmu_library(THIRDPARTY / "mass_spring.c", root / "MassSpring.so")
    md = (THIRDPARTY / "modelDescription.xml").read_text()
    binary = binary_member("MassSpring")
    out = {
        "ok": zip_fmu({"modelDescription.xml": md.encode(), binary: lib}, root / "MassSpring.fmu"),
        "me_only": zip_fmu(
            {"modelDescription.xml": md.replace(
                'CoSimulation modelIdentifier="MassSpring" '
                'canHandleVariableCommunicationStepSize="true"',
                'ModelExchange modelIdentifier="MassSpring"').encode(),
             binary: lib},
            root / "MassSpringME.fmu",
        ),
        "fmi1": zip_fmu(
            {"modelDescription.xml": (
                b'<?xml version="1.0" encoding="UTF-8"?>\n'
                b'<fmiModelDescription fmiVersion="1.0" modelName="Old" modelIdentifier="Old" '
                b'guid="{0}" numberOfContinuousStates="0" numberOfEventIndicators="0">'
                b'<ModelVariables/></fmiModelDescription>\n')},
            root / "Old.fmu",
        ),
        "no_md": zip_fmu({"resources/readme.txt": b"nothing here"}, root / "Empty.fmu"),
    }
    not_zip = root / "NotAZip.fmu"
    not_zip.write_text("this is not a zip archive")
    out["not_zip"] = not_zip
    return out


@pytest.fixture(scope="session")
def hard_stop_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The FMI 2.0 model-exchange-only HardStop FMU (state and time events, get/set state)."""
    from fmu_testing import build_test_fmu

    root = tmp_path_factory.mktemp("hardstop")
    return build_test_fmu(THIRDPARTY / "hard_stop", "HardStop", root / "HardStop.fmu", 2)


@pytest.fixture(scope="session")
def arrays_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The FMI 3.0 Arrays FMU (array, Float32, Int32/Int64 and Boolean I/O, structural
    parameter ``n``): ``"ok"`` without get/set state, ``"state"`` declaring it."""
    from fmu_testing import build_test_fmu

    root = tmp_path_factory.mktemp("arrays")
    ok = build_test_fmu(THIRDPARTY / "arrays", "Arrays", root / "Arrays.fmu", 3)
    md = (THIRDPARTY / "arrays" / "modelDescription.xml").read_text().replace(
        'canHandleVariableCommunicationStepSize="true"',
        'canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true"')
    state = build_test_fmu(THIRDPARTY / "arrays", "Arrays", root / "ArraysState.fmu", 3, md)
    return {"ok": ok, "state": state}


# -- the report tests: a short run of the paper experiment (tests/report/) -------------
# 1 s trials, 10 trials, every trial kept, with its convergence analysis and the committed
# example's claim table: enough for every figure, table and section of a report.

REPORT_EXAMPLE = Path(__file__).resolve().parents[1] / "docs" / "example-report"


@pytest.fixture(scope="session")
def short_run_dir(tmp_path_factory) -> Path:
    from ilc_cosim.analysis import analyze_experiment, write_analysis
    from ilc_cosim.config import paper_experiment
    from ilc_cosim.results.run_store import record_run

    cfg = paper_experiment()
    cfg = dataclasses.replace(cfg, iterations=10,
                              trial=dataclasses.replace(cfg.trial, duration=1.0))
    out = tmp_path_factory.mktemp("short") / "paper"
    record_run(cfg, out, quiet=True)
    write_analysis(analyze_experiment(cfg, horizon=20), out, figures=False)
    # the committed studies of the example report (measured on the full paper run): the
    # report shows their tables and figures whenever the run directory holds them
    for study in ("claim.json", "bandwidth.json"):
        shutil.copy(REPORT_EXAMPLE / "data" / study, out / study)
    return out


@pytest.fixture
def short_run(short_run_dir: Path):
    from ilc_cosim.results.run_store import load_run

    return load_run(short_run_dir)
