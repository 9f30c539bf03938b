"""Reports: self-contained HTML with every figure, a PDF with the key text; and the
paper experiment checked against its committed regression baseline."""

from __future__ import annotations

import warnings
from html.parser import HTMLParser
from pathlib import Path

import pytest

from ilc_cosim.config import paper_literal_experiment
from ilc_cosim.exceptions import InitialConditionWarning
from ilc_cosim.master.experiment import run_experiment
from ilc_cosim.report import FIGURE_TITLES, write_report
from ilc_cosim.report.formatting import fmt
from ilc_cosim.results.regression import check_baseline
from ilc_cosim.results.run_store import load_run, save_run

BASELINE = Path(__file__).parents[1] / "data" / "baselines" / "paper_literal"


class _Collector(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.resources: list[str] = []
        self.figures: list[str] = []
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("src", "href"):
            if key in a:
                self.resources.append(a[key])
        if tag == "figure":
            self.figures.append(a.get("id", ""))

    def handle_data(self, data):
        self.text.append(data)


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory) -> Path:
    """The full literal paper experiment (30 iterations through the FMU), saved."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InitialConditionWarning)
        result = run_experiment(paper_literal_experiment(), quiet=True, keep_trials=True)
    return save_run(result, tmp_path_factory.mktemp("paper") / "run")


def test_paper_experiment_matches_the_committed_baseline(paper_run: Path) -> None:
    result = check_baseline(load_run(paper_run), BASELINE)
    assert result.ok, result.summary()
    assert result.n_checked == 2 * 30 * 5 * 2  # laws x iterations x signals x columns


def test_report_includes_the_convergence_analysis(paper_run: Path, tmp_path: Path) -> None:
    import dataclasses
    import shutil

    from ilc_cosim.analysis import analyze_experiment, write_analysis

    run_dir = tmp_path / "run"
    shutil.copytree(paper_run, run_dir)
    cfg = paper_literal_experiment()
    short = dataclasses.replace(cfg, trial=dataclasses.replace(cfg.trial, duration=0.3))
    reports = analyze_experiment(short, horizon=20)
    write_analysis(reports, run_dir)
    html_path, pdf_path = write_report(load_run(run_dir), tmp_path / "rep")
    parser = _Collector()
    parser.feed(html_path.read_text())
    assert "fig-analysis" in parser.figures
    text = " ".join(parser.text)
    # the report shows the analysis' own figures, formatted as the table formats them
    assert "Convergence analysis" in text
    assert fmt(reports[0].norm_bound) in text and reports[0].verdict in text


def test_html_is_self_contained_and_holds_every_figure(paper_run: Path, tmp_path: Path) -> None:
    html_path, pdf_path = write_report(load_run(paper_run), tmp_path, formats=("html", "pdf"))
    parser = _Collector()
    parser.feed(html_path.read_text())
    assert parser.resources, "no figures embedded"
    # figures inline as PNG, equations as SVG: nothing is fetched from elsewhere
    assert all(r.startswith(("data:image/png;base64,", "data:image/svg+xml;base64,"))
               for r in parser.resources if not r.startswith("#"))
    assert sum(r.startswith("data:image/svg+xml") for r in parser.resources) >= 2  # equations
    # every figure of a run; the analysis and bandwidth figures need analysis.json and
    # bandwidth.json, which this run lacks
    expected = [f"fig-{k}" for k in FIGURE_TITLES if k not in ("analysis", "bandwidth")]
    assert sorted(parser.figures) == sorted(expected)
    text = " ".join(parser.text)
    run = load_run(paper_run)
    for law in ("pd", "self_learning"):
        assert law in text
        final = run.curve(law, "x")[-1]
        assert fmt(float(final)) in text
    assert "sha256" in text and "InitialConditionWarning" in text
    # the summary says the warning in plain words, with the implausible peak torque in kN·m
    assert "Peak torque 2" in text and "kN·m" in text and "far above any real actuator" in text

    from pypdf import PdfReader

    reader = PdfReader(pdf_path)
    pdf_text = "\n".join(page.extract_text() for page in reader.pages)
    flat = " ".join(pdf_text.split())
    for law in ("pd", "self_learning"):
        assert law in pdf_text
        assert fmt(float(run.curve(law, "q1")[-1])) in pdf_text
    for key, title in FIGURE_TITLES.items():
        if key not in ("analysis", "bandwidth"):  # not in this run (see above)
            assert title in flat, title
