"""A :class:`~ilc_cosim.report.document.Document` as a typeset PDF (ReportLab): real
paragraphs in a serif face, tables with aligned columns, numbered captions, a table of
contents, page numbers and PDF bookmarks.

Figures and equations stay vector: ReportLab lays out a placeholder of the right size and
records where it landed; each matplotlib figure (or mathtext equation) is rendered as a
one-page PDF and merged onto that spot with pypdf.
"""

from __future__ import annotations

import io
from pathlib import Path

from ilc_cosim.atomic import atomic_write_bytes
from ilc_cosim.report.document import (
    Bullets,
    Callout,
    Document,
    Equation,
    FigureBlock,
    Heading,
    Paragraph,
    Table,
    anchor_of,
    split_bold,
)
from ilc_cosim.report.style import equation_bytes, figure_bytes

__all__ = ["render_pdf", "BODY_FONT"]

#: the fonts (STIX: Times-like with full Unicode; shipped with matplotlib)
BODY_FONT = "STIX"
_FONT_FILES = {"STIX": "STIXGeneral.ttf", "STIX-Bold": "STIXGeneralBol.ttf",
               "STIX-Italic": "STIXGeneralItalic.ttf", "STIX-BoldItalic": "STIXGeneralBolIta.ttf",
               "Mono": "DejaVuSansMono.ttf"}


def _register_fonts() -> None:
    import matplotlib
    from reportlab.lib.fonts import addMapping
    from reportlab.pdfbase import pdfmetrics
    from reportlab.pdfbase.ttfonts import TTFont

    if BODY_FONT in pdfmetrics.getRegisteredFontNames():
        return
    root = Path(matplotlib.get_data_path()) / "fonts" / "ttf"
    for name, file in _FONT_FILES.items():
        pdfmetrics.registerFont(TTFont(name, str(root / file)))
    addMapping(BODY_FONT, 0, 0, "STIX")
    addMapping(BODY_FONT, 1, 0, "STIX-Bold")
    addMapping(BODY_FONT, 0, 1, "STIX-Italic")
    addMapping(BODY_FONT, 1, 1, "STIX-BoldItalic")


def _styles() -> dict:
    from reportlab.lib.colors import HexColor
    from reportlab.lib.enums import TA_JUSTIFY
    from reportlab.lib.styles import ParagraphStyle

    base = ParagraphStyle("body", fontName=BODY_FONT, fontSize=10.5, leading=13.6,
                          alignment=TA_JUSTIFY, spaceAfter=5)
    return {
        "body": base,
        "lead": ParagraphStyle("lead", parent=base, fontSize=11.5, leading=15),
        "small": ParagraphStyle("small", parent=base, fontSize=9.5, leading=12,
                                textColor=HexColor("#444444")),
        "title": ParagraphStyle("title", parent=base, fontName="STIX-Bold", fontSize=20,
                                leading=24, alignment=0, spaceAfter=4),
        "subtitle": ParagraphStyle("subtitle", parent=base, fontSize=11, alignment=0,
                                   textColor=HexColor("#555555"), spaceAfter=12),
        "h1": ParagraphStyle("h1", parent=base, fontName="STIX-Bold", fontSize=14, leading=17,
                             alignment=0, spaceBefore=12, spaceAfter=6, keepWithNext=1),
        "h2": ParagraphStyle("h2", parent=base, fontName="STIX-Bold", fontSize=11.5,
                             leading=14, alignment=0, spaceBefore=8, spaceAfter=4,
                             keepWithNext=1),
        "caption": ParagraphStyle("caption", parent=base, fontSize=9.5, leading=11.8,
                                  spaceBefore=4, spaceAfter=8),
        "cell": ParagraphStyle("cell", parent=base, fontSize=8.6, leading=10.2, alignment=0,
                               spaceAfter=0),
        "cellr": ParagraphStyle("cellr", parent=base, fontSize=8.6, leading=10.2, alignment=2,
                                spaceAfter=0),
        "head": ParagraphStyle("head", parent=base, fontName="STIX-Bold", fontSize=8.6,
                               leading=10.2, alignment=0, spaceAfter=0),
        "headr": ParagraphStyle("headr", parent=base, fontName="STIX-Bold", fontSize=8.6,
                                leading=10.2, alignment=2, spaceAfter=0),
        "bullet": ParagraphStyle("bullet", parent=base, leftIndent=14, bulletIndent=3,
                                 spaceAfter=3, alignment=0),
        "mono": ParagraphStyle("mono", parent=base, fontName="Mono", fontSize=7.2, leading=8.8,
                               alignment=0, leftIndent=14, bulletIndent=3, spaceAfter=3),
        "toc1": ParagraphStyle("toc1", parent=base, fontSize=10.5, leading=14, leftIndent=10),
    }


def _markup(text: str) -> str:
    from xml.sax.saxutils import escape

    return "".join(f"<b>{escape(t)}</b>" if bold else escape(t) for t, bold in split_bold(text))


def _table_flowables(t: Table, number: int, styles: dict, width: float) -> list:
    from reportlab.lib.colors import HexColor, black
    from reportlab.pdfbase.pdfmetrics import stringWidth
    from reportlab.platypus import KeepTogether, Spacer
    from reportlab.platypus import Paragraph as P
    from reportlab.platypus import Table as RLTable

    size, pad = styles["cell"].fontSize, 8.0

    def natural(text: str, bold: bool = False) -> float:  # + 1.5 pt: no wrap at equality
        return stringWidth(text, "STIX-Bold" if bold else "STIX", size) + pad + 1.5

    def longest_word(text: str, bold: bool = False) -> float:
        return max((natural(w, bold) for w in text.split()), default=pad)

    cols = range(len(t.header))
    nat = [max([natural(t.header[j], True)] + [natural(r[j]) for r in t.rows]) for j in cols]
    low = [max([longest_word(t.header[j], True)] + [longest_word(r[j]) if t.align[j] == "l"
                                                    else natural(r[j]) for r in t.rows])
           for j in cols]
    if sum(nat) <= width:
        widths = nat
    else:  # every column gets its longest word (numbers whole), the rest by need
        spare = max(width - sum(low), 0.0)
        need = [n - lo for n, lo in zip(nat, low, strict=True)]
        widths = [lo + spare * nd / (sum(need) or 1) for lo, nd in zip(low, need, strict=True)]
    head = [P(_markup(h), styles["headr" if a == "r" else "head"])
            for h, a in zip(t.header, t.align, strict=True)]
    body = [[P(_markup(c), styles["cellr" if a == "r" else "cell"])
             for c, a in zip(row, t.align, strict=True)] for row in t.rows]
    table = RLTable([head, *body], colWidths=widths, repeatRows=1, hAlign="LEFT")
    table.setStyle([
        ("LINEABOVE", (0, 0), (-1, 0), 1.0, black),
        ("LINEBELOW", (0, 0), (-1, 0), 0.6, black),
        ("LINEBELOW", (0, -1), (-1, -1), 1.0, black),
        ("VALIGN", (0, 0), (-1, -1), "TOP"),
        ("LEFTPADDING", (0, 0), (-1, -1), pad / 2),
        ("RIGHTPADDING", (0, 0), (-1, -1), pad / 2),
        ("TOPPADDING", (0, 0), (-1, -1), 1.5),
        ("BOTTOMPADDING", (0, 0), (-1, -1), 2.0),
        *[("BACKGROUND", (0, i), (-1, i), HexColor("#f4f4f4"))
          for i in range(2, len(t.rows) + 1, 2)],
    ])
    caption = P(f"<b>Table {number}.</b> {_markup(t.caption)}", styles["caption"])
    out = [KeepTogether([caption, table]) if len(t.rows) < 25 else caption, ]
    if len(t.rows) >= 25:
        out.append(table)
    for key, meaning in t.notes:
        out.append(P(f"<b>{_markup(key)}</b>: {_markup(meaning)}", styles["small"]))
    out.append(Spacer(1, 6))
    return out


def _graphic(gid: str, box_width: float, width: float, height: float, registry: dict,
             label: str = ""):
    """A placeholder ``box_width`` wide holding a ``width`` x ``height`` graphic centred in
    it; drawing records where the graphic landed (page, x, y, width, height) in
    ``registry``, and prints ``label`` (an equation number) at the right edge."""
    from reportlab.platypus import Flowable

    class Graphic(Flowable):
        def wrap(self, aw, ah):
            return box_width, height

        def draw(self) -> None:
            x, y = self.canv.absolutePosition(0, 0)
            registry[gid] = (self.canv.getPageNumber(), x + (box_width - width) / 2, y,
                             width, height)
            if label:
                self.canv.setFont(BODY_FONT, 10.5)
                self.canv.drawRightString(box_width, height / 2 - 3.5, label)

    return Graphic()


def _page_size(data: bytes) -> tuple[float, float]:
    from pypdf import PdfReader

    box = PdfReader(io.BytesIO(data)).pages[0].mediabox
    return float(box.width), float(box.height)


def _story(doc: Document, styles: dict, width: float, graphics: dict, registry: dict) -> list:
    from reportlab.platypus import KeepTogether, Spacer
    from reportlab.platypus import Paragraph as P
    from reportlab.platypus.tableofcontents import TableOfContents

    story: list = [P(_markup(doc.title), styles["title"]), P(_markup(doc.subtitle),
                                                             styles["subtitle"])]
    toc = TableOfContents()
    toc.levelStyles = [styles["toc1"]]
    toc.dotsMinLevel = 0
    n_tab = n_fig = n_eq = 0
    toc_done = False
    for b in doc.blocks:
        if isinstance(b, Heading):
            if b.level == 1 and not toc_done and b.text != "Summary":
                story += [P("Contents", styles["h1"]), toc, Spacer(1, 6)]
                toc_done = True
            p = P(_markup(b.text), styles["h1" if b.level == 1 else "h2"])
            p._bookmark = (anchor_of(b.text), b.text, b.level)
            story.append(p)
        elif isinstance(b, Paragraph):
            story.append(P(_markup(b.text), styles.get(b.style, styles["body"])))
        elif isinstance(b, Bullets):
            story += [P(_markup(i), styles["bullet"], bulletText="•") for i in b.items]
        elif isinstance(b, Callout):
            story.append(_callout(b, styles, width))
        elif isinstance(b, Table):
            n_tab += 1
            story += _table_flowables(b, n_tab, styles, width)
        elif isinstance(b, FigureBlock):
            n_fig += 1
            gid = f"fig-{b.key}"
            data = figure_bytes(b.figure, "pdf")
            w, h = _page_size(data)
            scale = min(1.0, width / w, 600.0 / h)
            graphics[gid] = data
            cap = P(f"<b>Figure {n_fig}.</b> <b>{_markup(b.title)}.</b> {_markup(b.caption)}",
                    styles["caption"])
            story.append(KeepTogether([Spacer(1, 4), _graphic(gid, width, w * scale,
                                                               h * scale, registry), cap]))
        elif isinstance(b, Equation):
            n_eq += 1
            gid = f"eq-{n_eq}"
            data = equation_bytes(b.tex, "pdf")
            w, h = _page_size(data)
            scale = min(1.0, 0.86 * width / w)
            graphics[gid] = data
            story += [Spacer(1, 2), _graphic(gid, width, w * scale, h * scale, registry,
                                             b.label), Spacer(1, 4)]
    return story


def _callout(b: Callout, styles: dict, width: float):
    from reportlab.lib.colors import HexColor
    from reportlab.platypus import Paragraph as P
    from reportlab.platypus import Table as RLTable

    style = styles["mono"] if b.kind == "note" else styles["bullet"]
    rows = [[P(f"<b>{_markup(b.title)}</b>", styles["body"])]]
    rows += [[P(_markup(i), style, bulletText="•")] for i in b.items]
    box = RLTable(rows, colWidths=[width - 8])
    color = "#e0a800" if b.kind == "warning" else "#999999"
    box.setStyle([("BACKGROUND", (0, 0), (-1, -1), HexColor("#fff8e1" if b.kind == "warning"
                                                           else "#f5f5f5")),
                  ("LINEBEFORE", (0, 0), (0, -1), 3, HexColor(color)),
                  ("LEFTPADDING", (0, 0), (-1, -1), 8), ("TOPPADDING", (0, 0), (-1, -1), 1),
                  ("BOTTOMPADDING", (0, 0), (-1, -1), 1)])
    return box


def _template(buf: io.BytesIO, doc: Document):
    from reportlab.lib.pagesizes import A4
    from reportlab.lib.units import cm
    from reportlab.platypus import BaseDocTemplate, Frame, PageTemplate

    class _Doc(BaseDocTemplate):
        def afterFlowable(self, flowable) -> None:
            mark = getattr(flowable, "_bookmark", None)
            if mark is None:
                return
            key, text, level = mark
            self.canv.bookmarkPage(key)
            self.canv.addOutlineEntry(text, key, level=level - 1, closed=False)
            if level == 1:
                self.notify("TOCEntry", (0, text, self.page, key))

    def footer(canvas, template) -> None:
        canvas.saveState()
        canvas.setFont(BODY_FONT, 8.5)
        canvas.drawString(template.leftMargin, 1.1 * cm, doc.title)
        canvas.drawRightString(A4[0] - template.rightMargin, 1.1 * cm, f"{canvas.getPageNumber()}")
        canvas.restoreState()

    t = _Doc(buf, pagesize=A4, leftMargin=2.2 * cm, rightMargin=2.2 * cm, topMargin=2.0 * cm,
             bottomMargin=2.0 * cm, title=doc.title, author="ilc-cosim", invariant=1,
             creator="ilc-cosim", producer="ilc-cosim")
    frame = Frame(t.leftMargin, t.bottomMargin, t.width, t.height, id="body")
    t.addPageTemplates([PageTemplate(id="page", frames=[frame], onPage=footer)])
    return t


def render_pdf(doc: Document, path: str | Path) -> Path:
    """Write ``doc`` as a PDF to ``path`` (atomically); return the path."""
    from pypdf import PdfReader, PdfWriter, Transformation

    _register_fonts()
    styles = _styles()
    buf = io.BytesIO()
    template = _template(buf, doc)
    graphics: dict[str, bytes] = {}
    registry: dict[str, tuple[int, float, float, float, float]] = {}
    story = _story(doc, styles, template.width, graphics, registry)
    template.multiBuild(story)
    writer = PdfWriter(clone_from=io.BytesIO(buf.getvalue()))
    for gid, (page, x, y, w, _) in registry.items():
        src = PdfReader(io.BytesIO(graphics[gid])).pages[0]
        sw = float(src.mediabox.width)
        writer.pages[page - 1].merge_transformed_page(
            src, Transformation().scale(w / sw, w / sw).translate(x, y))
    out = io.BytesIO()
    writer.write(out)
    path = Path(path)
    atomic_write_bytes(path, out.getvalue())
    return path
