"""A :class:`~ilc_cosim.report.document.Document` as one self-contained HTML page: figures
inline as PNG, equations inline as SVG, a table of contents, numbered tables and figures."""

from __future__ import annotations

import base64
import html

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

__all__ = ["render_html"]

_CSS = """
body{font-family:"STIX Two Text","STIXGeneral","Times New Roman",Times,serif;font-size:16px;
 line-height:1.45;max-width:980px;margin:2em auto;padding:0 1.2em;color:#1a1a1a}
h1{font-size:1.7em;margin-bottom:0.1em}.subtitle{color:#555;margin-top:0}
h2{font-size:1.3em;border-bottom:1px solid #ccc;padding-bottom:0.15em;margin-top:1.8em}
p.lead{font-size:1.05em}p.small{font-size:0.9em;color:#444}
nav.toc{background:#f6f6f6;border:1px solid #ddd;padding:0.4em 1.2em;margin:1em 0;
 font-size:0.95em}nav.toc ol{margin:0.3em 0;padding-left:1.4em}
table{border-collapse:collapse;margin:0.3em 0 0.4em;font-size:13.5px;
 font-variant-numeric:tabular-nums;border-top:1.5px solid #000;border-bottom:1.5px solid #000}
th{border-bottom:1px solid #000;font-weight:600;padding:3px 9px;vertical-align:bottom}
td{padding:2px 9px;vertical-align:top}td.r,th.r{text-align:right;white-space:nowrap}
td.l,th.l{text-align:left}tbody tr:nth-child(even){background:#fafafa}
.caption{font-size:14px;margin:1.2em 0 0.2em}.caption b{font-weight:700}
dl.notes{font-size:13px;margin:0.2em 0 1.4em;display:grid;grid-template-columns:max-content
 auto;column-gap:1em;row-gap:0.15em}dl.notes dt{font-weight:600}dl.notes dd{margin:0}
figure{margin:1.4em 0 1.8em}figure img{max-width:100%;display:block;margin:0 auto}
figcaption{font-size:14px;margin-top:0.4em}
.eq{display:flex;align-items:center;justify-content:center;margin:0.5em 0;position:relative}
.eq img{max-width:88%}.eq .label{position:absolute;right:0}
.callout{border-left:4px solid #e0a800;background:#fff8e1;padding:0.4em 1em;margin:0.8em 0;
 font-size:14.5px}.callout.note{border-color:#999;background:#f5f5f5;font-size:12.5px;
 font-family:"DejaVu Sans Mono",monospace}.callout h3{font-size:1em;margin:0.3em 0}
"""


def _inline(text: str) -> str:
    return "".join(f"<b>{html.escape(t)}</b>" if bold else html.escape(t)
                   for t, bold in split_bold(text))


def _table(t: Table, number: int) -> str:
    head = "".join(f"<th class='{a}'>{html.escape(h)}</th>" for h, a in zip(t.header, t.align,
                                                                         strict=True))
    body = "".join("<tr>" + "".join(f"<td class='{a}'>{html.escape(c)}</td>"
                                    for c, a in zip(row, t.align, strict=True)) + "</tr>"
                   for row in t.rows)
    notes = ""
    if t.notes:
        notes = "<dl class='notes'>" + "".join(
            f"<dt>{html.escape(k)}</dt><dd>{html.escape(v)}</dd>" for k, v in t.notes) + "</dl>"
    return (f"<p class='caption' id='tab-{t.key}'><b>Table {number}.</b> "
            f"{html.escape(t.caption)}</p><table id='table-{t.key}'><thead><tr>{head}</tr>"
            f"</thead><tbody>{body}</tbody></table>{notes}")


def _figure(f: FigureBlock, number: int) -> str:
    data = base64.b64encode(figure_bytes(f.figure, "png", dpi=150)).decode("ascii")
    return (f"<figure id='fig-{f.key}'><img alt='{html.escape(f.title)}' "
            f"src='data:image/png;base64,{data}'><figcaption><b>Figure {number}.</b> "
            f"<b>{html.escape(f.title)}.</b> {html.escape(f.caption)}</figcaption></figure>")


def _equation(e: Equation) -> str:
    data = base64.b64encode(equation_bytes(e.tex, "svg", size=15)).decode("ascii")  # 16 px
    alt = html.escape(e.tex.strip("$"))
    return (f"<div class='eq'><img alt='{alt}' src='data:image/svg+xml;base64,{data}'>"
            f"<span class='label'>{html.escape(e.label)}</span></div>")


def render_html(doc: Document) -> str:
    """``doc`` as one HTML document with every figure and equation inline."""
    toc = [b for b in doc.blocks if isinstance(b, Heading) and b.level == 1]
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
             f"<title>{html.escape(doc.title)}</title><style>{_CSS}</style></head><body>",
             f"<h1>{html.escape(doc.title)}</h1><p class='subtitle'>"
             f"{html.escape(doc.subtitle)}</p>"]
    if toc:
        parts.append("<nav class='toc'><b>Contents</b><ol>" + "".join(
            f"<li><a href='#{anchor_of(h.text)}'>{html.escape(h.text)}</a></li>" for h in toc)
            + "</ol></nav>")
    n_tab = n_fig = 0
    for b in doc.blocks:
        if isinstance(b, Heading):
            tag = "h2" if b.level == 1 else "h3"
            parts.append(f"<{tag} id='{anchor_of(b.text)}'>{html.escape(b.text)}</{tag}>")
        elif isinstance(b, Paragraph):
            parts.append(f"<p class='{b.style}'>{_inline(b.text)}</p>")
        elif isinstance(b, Bullets):
            parts.append("<ul>" + "".join(f"<li>{_inline(i)}</li>" for i in b.items) + "</ul>")
        elif isinstance(b, Callout):
            parts.append(f"<div class='callout {b.kind}'><h3>{html.escape(b.title)}</h3><ul>"
                         + "".join(f"<li>{_inline(i)}</li>" for i in b.items) + "</ul></div>")
        elif isinstance(b, Table):
            n_tab += 1
            parts.append(_table(b, n_tab))
        elif isinstance(b, FigureBlock):
            n_fig += 1
            parts.append(_figure(b, n_fig))
        elif isinstance(b, Equation):
            parts.append(_equation(b))
    parts.append("</body></html>")
    return "\n".join(parts)
