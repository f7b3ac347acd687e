"""One self-contained HTML page: headings, text, tables and figures, with no file or network reference outside it.

Figures are embedded as PNG data URIs (`metriclearn.plots.png_bytes`, fixed bytes), the style
is inline, every text is escaped, and the only links are in-page anchors (the contents list),
so the page reads the same offline, mailed or archived, and needs no JavaScript.

>>> import pandas as pd
>>> page = HtmlReport("demo")
>>> page.section("numbers")
>>> page.table(pd.DataFrame({"a": [1.5], "b": ["<x>"]}))
>>> text = page.render()
>>> '<a href="#numbers">numbers</a>' in text, "&lt;x&gt;" in text, "1.5000" in text
(True, True, True)
"""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Iterable

import pandas as pd

__all__ = ["HtmlReport"]

_STYLE = """
body { font-family: sans-serif; margin: 2em auto; max-width: 1400px; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.25em; border-bottom: 1px solid #ccc; } h3 { font-size: 1.05em; }
table { border-collapse: collapse; margin: 0.5em 0 1.2em; font-size: 0.85em; }
th, td { border: 1px solid #bbb; padding: 0.2em 0.6em; } td { text-align: right; } th { background: #eee; }
caption { caption-side: top; text-align: left; font-weight: bold; padding-bottom: 0.3em; }
img { max-width: 100%; } figure { margin: 0.5em 0 1.5em; } figcaption { font-size: 0.85em; color: #555; }
.note { font-size: 0.85em; color: #555; }
"""


def _anchor(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "section"


class HtmlReport:
    """An HTML page built section by section; `render` gives the whole text."""

    def __init__(self, title: str):
        self.title = title
        self._parts: list[str] = []
        self._sections: list[tuple[str, str]] = []

    def section(self, title: str) -> None:
        """A new section (h2), listed in the contents."""
        anchor = _anchor(title)
        while anchor in {a for a, _ in self._sections}:
            anchor += "-"
        self._sections.append((anchor, title))
        self._parts.append(f'<h2 id="{anchor}">{html.escape(title)}</h2>')

    def heading(self, text: str) -> None:
        self._parts.append(f"<h3>{html.escape(text)}</h3>")

    def paragraph(self, text: str, note: bool = False) -> None:
        kind = ' class="note"' if note else ""
        self._parts.append(f"<p{kind}>{html.escape(text)}</p>")

    def items(self, texts: Iterable[str]) -> None:
        entries = "".join(f"<li>{html.escape(t)}</li>" for t in texts)
        if entries:
            self._parts.append(f'<ul class="note">{entries}</ul>')

    def table(self, frame: pd.DataFrame, caption: str | None = None, index: bool = False, digits: int = 4) -> None:
        """`frame` as an HTML table, every column, numbers to `digits` decimals, missing values as n/a."""
        text = frame.to_html(index=index, escape=True, na_rep="n/a", border=0, float_format=lambda x: f"{x:.{digits}f}")
        if caption:
            text = text.replace(">", f"><caption>{html.escape(caption)}</caption>", 1)
        self._parts.append(text)

    def image(self, png: bytes, caption: str) -> None:
        """A PNG embedded as a data URI, with its caption."""
        data = base64.b64encode(png).decode("ascii")
        self._parts.append(
            f'<figure><img alt="{html.escape(caption)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>"
        )

    def render(self) -> str:
        contents = "".join(f'<li><a href="#{a}">{html.escape(t)}</a></li>' for a, t in self._sections)
        return (
            f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{html.escape(self.title)}</title>'
            f"<style>{_STYLE}</style></head>\n<body><h1>{html.escape(self.title)}</h1><nav><ul>{contents}</ul></nav>\n"
            + "\n".join(self._parts)
            + "\n</body></html>\n"
        )
