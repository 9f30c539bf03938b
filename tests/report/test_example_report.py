"""The committed example report (docs/example-report/) matches a fresh run of the paper
experiment in everything but timestamps and paths: the metric tables it was made from,
run.json, and the tables of report.html.

Regenerate it on purpose (README, "The committed example report")::

    ilc-cosim run --overwrite --claim && \
        ilc-cosim report runs/paper --out docs/example-report --overwrite
"""

from __future__ import annotations

import csv
import json
import warnings
from html.parser import HTMLParser
from pathlib import Path

import pytest

from ilc_cosim.config import paper_experiment
from ilc_cosim.exceptions import InitialConditionWarning
from ilc_cosim.report.content import report_content
from ilc_cosim.results.run_store import load_run, record_run

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "example-report"
#: run.json keys that differ between two runs of the same experiment on purpose
VOLATILE = {"created", "resumed", "source", "versions"}


@pytest.fixture(scope="module")
def fresh(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("example") / "paper"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InitialConditionWarning)
        record_run(paper_experiment(), out, quiet=True)
    return out


def _rows(path: Path) -> list[dict]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def _without_paths(info: dict) -> dict:
    info = {k: v for k, v in info.items() if k not in VOLATILE}
    info["plant"] = {k: v for k, v in info["plant"].items() if k != "fmu"}
    return info


@pytest.mark.parametrize("table", ["metrics.csv", "inputs.csv"])
def test_example_tables_match_a_fresh_run(fresh: Path, table: str) -> None:
    old, new = _rows(EXAMPLE / "data" / table), _rows(fresh / table)
    assert [list(r)[:3] for r in old] == [list(r)[:3] for r in new]
    keys = [k for k in old[0] if k not in ("law", "iteration", "signal", "input")]
    same_fmu = (json.loads((EXAMPLE / "data" / "run.json").read_text())["plant"]["sha256"]
                == json.loads((fresh / "run.json").read_text())["plant"]["sha256"])
    for a, b in zip(old, new, strict=True):
        assert [a[k] for k in ("law", "iteration")] == [b[k] for k in ("law", "iteration")]
        for k in keys:
            if same_fmu:  # the same FMU bytes: the run is reproduced bit for bit
                assert a[k] == b[k], (a, b)
            else:  # another compiler: last-bit rounding, grown at most ~1.3^30 ~ 3e3
                # times over 30 trials (the analysis's asymptotic rate), far below 1e-9
                assert float(a[k]) == pytest.approx(float(b[k]), rel=1e-9, abs=1e-300)


def test_example_run_json_matches_a_fresh_run(fresh: Path) -> None:
    old = json.loads((EXAMPLE / "data" / "run.json").read_text())
    new = json.loads((fresh / "run.json").read_text())
    assert old["status"] == "complete"
    assert _without_paths(old) == _without_paths(new)


class _Tables(HTMLParser):
    """The cells of every <table> of an HTML page, by the table's id, as [row][cell]."""

    def __init__(self) -> None:
        super().__init__()
        self.tables: dict[str, list[list[str]]] = {}
        self._table: list[list[str]] | None = None
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs) -> None:
        if tag == "table":
            key = dict(attrs).get("id", "").removeprefix("table-")
            self._table = self.tables.setdefault(key, [])
        elif tag == "tr":
            self._table.append([])
        elif tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag) -> None:
        if tag in ("td", "th") and self._cell is not None:
            self._table[-1].append("".join(self._cell))
            self._cell = None

    def handle_data(self, data) -> None:
        if self._cell is not None:
            self._cell.append(data)


def test_example_report_tables_match_a_fresh_run(fresh: Path) -> None:
    parser = _Tables()
    parser.feed((EXAMPLE / "report.html").read_text())
    content = report_content(load_run(fresh))  # a fresh run has no analysis or claim
    fresh_keys = [t.key for t in content.tables]
    # the example holds every table of a fresh run, and the analysis and claim tables
    assert sorted(parser.tables) == sorted([*fresh_keys, "analysis", "claim"])
    assert parser.tables["claim"][0] == ["claim", "protocol", "measure", "pd",
                                         "self_learning", "verdict"]
    for table in content.tables:
        assert parser.tables[table.key] == [list(table.header), *map(list, table.rows)], \
            table.key


def test_example_files_are_complete() -> None:
    for name in ("report.html", "report.pdf", "tracking.png", "gains.png", "tip_path.png",
                 "tip_error.png", "error_curves.png", "error_time.png", "peak_input.png",
                 "analysis.png", "learning_rate.png", "data/metrics.csv", "data/inputs.csv",
                 "data/run.json", "data/analysis.json", "data/claim.json"):
        assert (EXAMPLE / name).stat().st_size > 100, name


def test_default_run_and_report_directories_are_git_ignored() -> None:
    """``ilc-cosim run`` (the README's first command) leaves ``git status`` clean: it
    writes runs/<name>, reports/<name> and the FMU cache, all ignored, and never the
    committed example."""
    import shutil
    import subprocess

    root = EXAMPLE.parents[1]
    if shutil.which("git") is None or not (root / ".git").exists():
        pytest.skip("not a git checkout")
    written = ["runs/paper/run.h5", "runs/paper/run.json", "reports/paper/report.html",
               "reports/paper/tracking.png", "fmus/Robot3R.fmu",
               "fmus/.build/robot3r-fmi2-n1.json"]
    ignored = subprocess.run(["git", "check-ignore", *written], cwd=root, text=True,
                             capture_output=True).stdout.split()
    assert ignored == written
    tracked = subprocess.run(["git", "check-ignore", "docs/example-report/report.html"],
                             cwd=root, capture_output=True)
    assert tracked.returncode == 1  # the example is not ignored
