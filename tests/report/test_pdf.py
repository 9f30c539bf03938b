"""The typeset PDF and the HTML page: one content, two renderings. The PDF's extracted
text holds every table value whole (no number broken across lines), the claim's verdict,
a table of contents and page numbers; its figures are vector (no raster images)."""

from __future__ import annotations

import io
import re
from html.parser import HTMLParser

import pytest
from pypdf import PdfReader

from ilc_cosim.report.content import report_document
from ilc_cosim.report.writer import write_report

NUMBER = re.compile(r"^-?\d+(\.\d+)?(e[-+]\d+)?$")


@pytest.fixture(scope="module")
def written(short_run_dir, tmp_path_factory):
    from ilc_cosim.results.run_store import load_run

    run = load_run(short_run_dir)
    html_path, pdf_path = write_report(run, tmp_path_factory.mktemp("rep"))
    # read from bytes: a reader of the path holds the file open until garbage collection
    return report_document(run), html_path, PdfReader(io.BytesIO(pdf_path.read_bytes()))


def _lines(reader: PdfReader) -> list[str]:
    return [line for page in reader.pages for line in page.extract_text().splitlines()]


def test_pdf_text_holds_every_table_number_whole(written) -> None:
    doc, _, reader = written
    tokens = {tok for line in _lines(reader) for tok in line.split()}
    numbers = [c.split()[0] for t in doc.tables for r in t.rows for c in r
               if c.split() and NUMBER.match(c.split()[0])]
    assert len(numbers) > 100  # the tables are full of numbers
    missing = sorted({n for n in numbers if n not in tokens})
    assert not missing, f"numbers broken or lost in the PDF text: {missing[:10]}"


def test_pdf_holds_the_claim_verdict_and_the_summary(written) -> None:
    _, _, reader = written
    text = " ".join(" ".join(_lines(reader)).split())
    assert "The paper's claim (self-learning PD-ILC is faster and more accurate" in text
    claim = re.search(r'"faster" holds in (\d+), fails in (\d+) and is tied in (\d+) of (\d+) '
                      "comparisons", text)
    assert claim and sum(map(int, claim.groups()[:3])) == int(claim.group(4))
    assert "does not hold" in text  # the claim table's verdict column
    assert "Summary" in text and "Contents" in text
    assert "max |e|" in text and "rad" in text


def test_pdf_has_numbered_pages_a_contents_and_vector_figures(written) -> None:
    _, _, reader = written
    assert len(reader.pages) >= 5
    for i, page in enumerate(reader.pages, start=1):
        footer = page.extract_text().splitlines()[0]  # drawn before the page's content
        assert footer == f"ilc-cosim report: paper {i}", (i, footer)
        assert not list(page.images), f"page {i} holds a raster image"
    titles = [o.title for o in reader.outline if not isinstance(o, list)]
    assert titles[:3] == ["Summary", "Experiment", "Learning laws"]


class _Text(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.text: list[str] = []

    def handle_data(self, data) -> None:
        self.text.append(data)


def test_html_and_pdf_carry_the_same_content(written) -> None:
    doc, html_path, reader = written
    parser = _Text()
    parser.feed(html_path.read_text())
    html_text = " ".join(" ".join(parser.text).split())
    pdf_text = " ".join(" ".join(_lines(reader)).split())
    for n, t in enumerate(doc.tables, start=1):
        caption = f"Table {n}. {t.caption}"
        assert caption in html_text
        assert caption[:60] in pdf_text, caption
    for n, f in enumerate(doc.figures, start=1):
        assert f"Figure {n}. {f.title}." in html_text
        assert f"Figure {n}. {f.title}." in pdf_text
