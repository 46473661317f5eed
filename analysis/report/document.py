"""A small document — headings, paragraphs, tables, images — rendered as Markdown and as HTML.

The comparison (``comparison.md``) and the run report (``report.md``,
``report.html``) are written from the same blocks, so both renderings hold
the same text, tables and figures.  Table cells are given as text (the caller
formats its numbers, e.g. with :func:`format_number`); image paths are kept as
given, so relative paths keep working when the directory is copied.
"""

from __future__ import annotations

import html
import re
from dataclasses import dataclass, field

import numpy as np
import pandas as pd


def format_number(x: float, digits: int = 4) -> str:
    """``x`` with ``digits`` significant digits (``.4g``), thousands without exponent, NaN as an em dash."""
    if x is None or pd.isna(x):
        return "—"
    x = float(x)
    if not np.isfinite(x):
        return "—"
    if abs(x) >= 10 ** digits:
        return f"{x:.0f}"
    return f"{x:.{digits}g}"


def format_p(p: float) -> str:
    """A p-value: three significant digits, ``< 1e-6`` below that."""
    if p is None or pd.isna(p):
        return "—"
    return "< 1e-6" if p < 1e-6 else f"{p:.3g}"


def _inline_html(text: str) -> str:
    """Markdown inline ``**bold**`` and ```code``` as HTML, everything else escaped."""
    escaped = html.escape(text)
    escaped = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", escaped)
    return re.sub(r"`(.+?)`", r"<code>\1</code>", escaped)


@dataclass
class Document:
    """An ordered list of blocks; :meth:`markdown` and :meth:`html` render it.

    Parameters
    ----------
    title : str
        The level-1 heading (and the HTML page title).
    """

    title: str
    blocks: list[tuple[str, object]] = field(default_factory=list)

    def heading(self, text: str, level: int = 2) -> Document:
        """Add a heading of ``level`` (2 = section, 3 = subsection)."""
        self.blocks.append((f"h{level}", text))
        return self

    def paragraph(self, text: str) -> Document:
        """Add a paragraph (Markdown inline syntax is kept verbatim in the Markdown rendering)."""
        self.blocks.append(("p", text))
        return self

    def table(self, frame: pd.DataFrame, align: str | None = None) -> Document:
        """Add a table: the columns of ``frame`` as header, its cells as text (index not shown).

        ``align`` has one letter per column, ``l`` or ``r`` (default: the first
        column left, the others right, as for a column of names and columns of numbers).
        """
        align = align or "l" + "r" * (frame.shape[1] - 1)
        if len(align) != frame.shape[1] or set(align) - {"l", "r"}:
            raise ValueError(f"align = {align!r}: need one of l/r per column ({frame.shape[1]})")
        self.blocks.append(("table", (frame.astype(str), align)))
        return self

    def image(self, path: str, caption: str) -> Document:
        """Add a figure at ``path`` (relative to the document) with ``caption`` as its alt text and caption."""
        self.blocks.append(("img", (path, caption)))
        return self

    def markdown(self) -> str:
        """The document as Markdown (pipe tables, ``![caption](path)`` images)."""
        lines = [f"# {self.title}", ""]
        for kind, content in self.blocks:
            if kind.startswith("h"):
                lines += ["#" * int(kind[1:]) + f" {content}", ""]
            elif kind == "p":
                lines += [str(content), ""]
            elif kind == "table":
                frame, align = content
                escape = lambda cell: str(cell).replace("|", "\\|")  # noqa: E731
                lines.append("| " + " | ".join(escape(c) for c in frame.columns) + " |")
                lines.append("|" + "|".join("---" if a == "l" else "---:" for a in align) + "|")
                lines += ["| " + " | ".join(escape(c) for c in row) + " |" for row in frame.itertuples(index=False)]
                lines.append("")
            else:
                path, caption = content
                lines += [f"![{caption}]({path})", "", f"*{caption}*", ""]
        return "\n".join(lines)

    def html(self) -> str:
        """The document as one HTML page (inline CSS, tables aligned as given, ``<img>`` figures)."""
        body = [f"<h1>{html.escape(self.title)}</h1>"]
        for kind, content in self.blocks:
            if kind.startswith("h"):
                body.append(f"<{kind}>{html.escape(str(content))}</{kind}>")
            elif kind == "p":
                body.append(f"<p>{_inline_html(str(content))}</p>")
            elif kind == "table":
                frame, align = content
                sides = ["left" if a == "l" else "right" for a in align]
                row = lambda tag, cells: "<tr>" + "".join(  # noqa: E731
                    f'<{tag} style="text-align:{side}">{_inline_html(str(c))}</{tag}>'
                    for c, side in zip(cells, sides)) + "</tr>"
                body.append("<table>\n<thead>" + row("th", frame.columns) + "</thead>\n<tbody>\n"
                            + "\n".join(row("td", r) for r in frame.itertuples(index=False)) + "\n</tbody></table>")
            else:
                path, caption = content
                body.append(f'<figure><img src="{html.escape(path)}" alt="{html.escape(caption)}">'
                            f"<figcaption>{html.escape(caption)}</figcaption></figure>")
        style = ("body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}"
                 "table{border-collapse:collapse;margin:1em 0;font-size:90%}"
                 "th,td{padding:2px 8px;border-bottom:1px solid #ccc}img{max-width:100%}")
        return ("<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\">"
                f"<title>{html.escape(self.title)}</title><style>{style}</style></head>\n<body>\n"
                + "\n".join(body) + "\n</body></html>\n")
