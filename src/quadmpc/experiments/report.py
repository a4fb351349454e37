"""A small document model rendered both as Markdown and as a self-contained HTML page.

A report is a list of blocks (:class:`Heading`, :class:`Para`, :class:`Table`,
:class:`Figure`, :class:`RawHTML`). :func:`to_markdown` references figures by relative path;
:func:`to_html` embeds them as base64 PNG and inlines any JavaScript given (plotly), so the
page works offline and can be mailed as one file.
"""

from __future__ import annotations

import base64
import html
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["Block", "Bullets", "Figure", "Heading", "Para", "RawHTML", "Table", "fmt_num",
           "to_html", "to_markdown"]


@dataclass(frozen=True)
class Heading:
    """Section heading (level 1–4)."""

    text: str
    level: int = 2


@dataclass(frozen=True)
class Para:
    """A paragraph; ``*emphasis*``, ``**bold**`` and ``code`` in backticks are rendered."""

    text: str


@dataclass(frozen=True)
class Table:
    """A table of already formatted cells."""

    columns: Sequence[str]
    rows: Sequence[Sequence[str]]
    caption: str = ""


@dataclass(frozen=True)
class Figure:
    """A PNG figure, by path relative to the report folder."""

    path: str
    caption: str


@dataclass(frozen=True)
class RawHTML:
    """HTML only (e.g. an interactive plot); ``markdown`` is shown in its place in report.md."""

    html: str
    markdown: str = ""


@dataclass
class Bullets:
    """A bulleted list of paragraphs."""

    items: list[str] = field(default_factory=list)


Block = Heading | Para | Table | Figure | RawHTML | Bullets


def fmt_num(v: Any, digits: int = 4) -> str:
    """Format a number compactly (``3 sig. digits`` style, scientific below 1e-3); NaN → ``—``."""
    if v is None:
        return "—"
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            return "—"
        if v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e5):
            return f"{v:.{digits - 1}e}"
        return f"{v:.{digits}g}"
    return str(v)


def _md_cell(s: str) -> str:
    return s.replace("|", "\\|").replace("\n", " ")


def to_markdown(blocks: Sequence[Block]) -> str:
    """Render ``blocks`` as GitHub-flavoured Markdown."""
    out: list[str] = []
    for b in blocks:
        if isinstance(b, Heading):
            out.append("#" * b.level + " " + b.text)
        elif isinstance(b, Para):
            out.append(b.text)
        elif isinstance(b, Bullets):
            out.append("\n".join(f"- {it}" for it in b.items))
        elif isinstance(b, Table):
            lines = []
            if b.caption:
                lines.append(f"*{b.caption}*\n")
            lines.append("| " + " | ".join(_md_cell(c) for c in b.columns) + " |")
            lines.append("|" + "|".join("---" for _ in b.columns) + "|")
            for r in b.rows:
                lines.append("| " + " | ".join(_md_cell(str(c)) for c in r) + " |")
            out.append("\n".join(lines))
        elif isinstance(b, Figure):
            out.append(f"![{b.caption}]({b.path})\n\n*{b.caption}*")
        elif isinstance(b, RawHTML):
            if b.markdown:
                out.append(b.markdown)
    return "\n\n".join(out) + "\n"


_INLINE = [(re.compile(r"`([^`]+)`"), r"<code>\1</code>"),
           (re.compile(r"\*\*([^*]+)\*\*"), r"<strong>\1</strong>"),
           (re.compile(r"(?<![\w*])\*([^*\s][^*]*)\*(?![\w*])"), r"<em>\1</em>")]


def _inline(text: str) -> str:
    s = html.escape(text, quote=False)
    for pat, rep in _INLINE:
        s = pat.sub(rep, s)
    return s


_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;max-width:1100px;
margin:2em auto;padding:0 1em;color:#222;line-height:1.45}
h1{border-bottom:2px solid #ddd;padding-bottom:.2em}h2{border-bottom:1px solid #eee;margin-top:2em}
table{border-collapse:collapse;margin:.6em 0 1.2em;font-size:.88em}
th,td{border:1px solid #ccc;padding:.25em .55em;text-align:right}
th{background:#f3f3f3}td:first-child,th:first-child{text-align:left}
caption{caption-side:top;text-align:left;font-style:italic;margin-bottom:.3em}
figure{margin:1em 0}figure img{max-width:100%;border:1px solid #eee}
figcaption{font-style:italic;color:#444;font-size:.92em}
code{background:#f5f5f5;padding:0 .2em;border-radius:3px}
.toc{background:#fafafa;border:1px solid #eee;padding:.5em 1.2em}
"""


def to_html(blocks: Sequence[Block], title: str, root: str | Path,
            head_scripts: Sequence[str] = ()) -> str:
    """Render ``blocks`` as one self-contained HTML page.

    Parameters
    ----------
    blocks : sequence of Block
    title : str
    root : str or Path
        Folder the figure paths are relative to (their PNGs are embedded as base64).
    head_scripts : sequence of str
        JavaScript sources inlined in ``<head>`` (e.g. plotly.js), so nothing is fetched.
    """
    rootp = Path(root)
    body: list[str] = []
    toc: list[str] = []
    n_h = 0
    for b in blocks:
        if isinstance(b, Heading):
            n_h += 1
            anchor = f"s{n_h}"
            lvl = min(max(b.level, 1), 4)
            body.append(f'<h{lvl} id="{anchor}">{_inline(b.text)}</h{lvl}>')
            if lvl == 2:
                toc.append(f'<li><a href="#{anchor}">{_inline(b.text)}</a></li>')
        elif isinstance(b, Para):
            body.append(f"<p>{_inline(b.text)}</p>")
        elif isinstance(b, Bullets):
            body.append("<ul>" + "".join(f"<li>{_inline(i)}</li>" for i in b.items) + "</ul>")
        elif isinstance(b, Table):
            cap = f"<caption>{_inline(b.caption)}</caption>" if b.caption else ""
            head = "".join(f"<th>{_inline(c)}</th>" for c in b.columns)
            rows = "".join("<tr>" + "".join(f"<td>{_inline(str(c))}</td>" for c in r) + "</tr>"
                           for r in b.rows)
            body.append(f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{rows}"
                        "</tbody></table>")
        elif isinstance(b, Figure):
            p = rootp / b.path
            if p.is_file():
                data = base64.b64encode(p.read_bytes()).decode("ascii")
                img = (f'<img alt="{html.escape(b.caption)}" '
                       f'src="data:image/png;base64,{data}">')
            else:
                img = f"<p><em>figure {html.escape(b.path)} missing</em></p>"
            body.append(f"<figure>{img}<figcaption>{_inline(b.caption)}</figcaption></figure>")
        elif isinstance(b, RawHTML):
            body.append(b.html)
    scripts = "".join(f'<script type="text/javascript">{s}</script>' for s in head_scripts)
    # error trap first, ready flag last: a headless browser (tests) can read both from the DOM
    trap = ("<script>window.__reportErrors=[];window.addEventListener('error',function(e){"
            "window.__reportErrors.push(String(e.message));document.documentElement."
            "setAttribute('data-js-errors',window.__reportErrors.join(' | '));});</script>")
    ready = ("<script>window.addEventListener('load',function(){document.documentElement."
             "setAttribute('data-report-ready',String(document.querySelectorAll('figure img')"
             ".length)+' images, '+String(document.querySelectorAll('.js-plotly-plot').length)"
             "+' interactive');});</script>")
    toc_html = f'<nav class="toc"><strong>Contents</strong><ul>{"".join(toc)}</ul></nav>'
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title)}</title>"
            '<meta name="viewport" content="width=device-width, initial-scale=1">'
            f"<style>{_CSS}</style>{trap}{scripts}</head><body>"
            f"<h1>{html.escape(title)}</h1>{toc_html}{''.join(body)}{ready}</body></html>\n")
