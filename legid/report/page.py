"""The report's pages: ``report.md`` (figures linked) and ``report.html`` (one self-contained
file, figures embedded as base64 PNG, tables styled), from the same Markdown.

The HTML is rendered by markdown-it-py (CommonMark with tables); no script, no external file.
"""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Mapping
from pathlib import Path

from legid.analysis import Analysis
from legid.summary import markdown_summary

REPORT_NAME = "report.md"
HTML_NAME = "report.html"
TITLES = {"fits": "Torque fits (Figs. 3–4)", "validation": "Validation and conditioning",
          "parameters": "Base parameters", "signals": "Joint signals",
          "contacts": "Contact forces"}
STYLE = """
body { font-family: system-ui, sans-serif; max-width: 1400px; margin: 2em auto; padding: 0 1em;
       color: #222; background: #fff; line-height: 1.4; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.85em; display: block;
        overflow-x: auto; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.5em; text-align: right; white-space: nowrap; }
th { background: #f2f2f2; }
td:first-child, th:first-child, td:has(code) { text-align: left; }
code { font-size: 0.9em; }
img { max-width: 100%; height: auto; display: block; margin: 0.5em 0 1.5em; }
figcaption { font-size: 0.9em; color: #555; }
"""


def markdown_page(analysis: Analysis, sections: Mapping[str, list[tuple[str, str]]]) -> str:
    """``report.md``: the summary, then each section's figures (caption, PNG file name)."""
    parts = [markdown_summary(analysis).rstrip()]
    for key, title in TITLES.items():
        figures = sections.get(key, [])
        if figures:
            parts.append(f"## {title}")
            parts += [f"![{caption}]({file})" for caption, file in figures]
    return "\n\n".join(parts) + "\n"


_IMAGE = re.compile(r'<img src="([^"]+)" alt="([^"]*)"\s*/?>')


def html_page(markdown: str, folder: Path, title: str) -> str:
    """``report.html`` from ``report.md``'s text: each linked PNG of ``folder`` embedded."""
    from markdown_it import MarkdownIt

    body = MarkdownIt("commonmark", {"html": False}).enable("table").render(markdown)

    def embed(match: re.Match[str]) -> str:
        name, caption = html.unescape(match.group(1)), match.group(2)
        data = base64.b64encode((folder / Path(name).name).read_bytes()).decode("ascii")
        return (f'<figure><img src="data:image/png;base64,{data}" alt="{caption}">'
                f"<figcaption>{caption}</figcaption></figure>")

    body = _IMAGE.sub(embed, body)
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f"<title>{html.escape(title)}</title><style>{STYLE}</style></head>\n"
            f"<body>\n{body}</body></html>\n")


__all__ = ["HTML_NAME", "REPORT_NAME", "html_page", "markdown_page"]
