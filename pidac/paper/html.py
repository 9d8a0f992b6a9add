"""``report.html``: the reproduction report as one self-contained HTML page, readable offline.

The Markdown of ``report.md`` (headings, paragraphs, lists, pipe tables, code, emphasis, images)
is converted with the ``markdown`` package (extensions ``tables``, ``fenced_code``, ``sane_lists``);
every ``<img src="...">`` (and every link to an image) that names a file beside the report is
replaced by a ``data:`` URI
holding the file base64-encoded, so the page needs no other file and no network. A short style
sheet is inlined in ``<head>``. An image that is missing stays a relative link, and
:func:`report_html` lists it in its return value (the report is still written).
"""
from __future__ import annotations

import base64
import html
import mimetypes
import re
from pathlib import Path

__all__ = ["markdown_to_html", "embed_images", "report_html", "write_report_html"]

_STYLE = """
body { font-family: system-ui, sans-serif; max-width: 62em; margin: 2em auto; padding: 0 1em;
       line-height: 1.45; color: #222; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.92em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.55em; text-align: left; vertical-align: top; }
th { background: #eee; }
code, pre { font-family: ui-monospace, monospace; font-size: 0.92em; background: #f5f5f5; }
pre { padding: 0.6em; overflow-x: auto; }
img { max-width: 100%; }
"""

_IMG = re.compile(r'(<img\b[^>]*?\bsrc=")([^"]+)(")', re.I)
_LINK = re.compile(r'(<a\b[^>]*?\bhref=")([^"]+\.(?:png|jpe?g|svg|gif))(")', re.I)


def markdown_to_html(text: str) -> str:
    r"""The HTML body of Markdown ``text`` (pipe tables and fenced code included).

    >>> print(markdown_to_html("| a | b |\n|---|---|\n| 1 | **2** |"))
    <table>
    <thead>
    <tr>
    <th>a</th>
    <th>b</th>
    </tr>
    </thead>
    <tbody>
    <tr>
    <td>1</td>
    <td><strong>2</strong></td>
    </tr>
    </tbody>
    </table>
    """
    import markdown
    return markdown.markdown(text, extensions=["tables", "fenced_code", "sane_lists"],
                             output_format="html")


def embed_images(body: str, base: Path) -> tuple[str, list[str]]:
    """``body`` with every ``<img src>`` naming a file under ``base``, and every link to such an
    image (``<a href="fig/error.png">``), as a base64 ``data:`` URI.

    Returns (html, missing): the sources left as they were because no such file exists.
    Absolute URLs (``http:``, ``data:`` ...) are left alone.
    """
    missing: list[str] = []

    def sub(m: re.Match) -> str:
        src = html.unescape(m.group(2))
        if re.match(r"^[a-z][a-z0-9+.-]*:", src, re.I):
            return m.group(0)
        f = base / src
        if not f.is_file():
            missing.append(src)
            return m.group(0)
        mime = mimetypes.guess_type(f.name)[0] or "application/octet-stream"
        data = base64.b64encode(f.read_bytes()).decode("ascii")
        return f"{m.group(1)}data:{mime};base64,{data}{m.group(3)}"

    return _LINK.sub(sub, _IMG.sub(sub, body)), missing


def report_html(text: str, base: Path, title: str | None = None) -> tuple[str, list[str]]:
    """A whole HTML page from Markdown ``text`` whose images are relative to ``base``.

    The title is the first ``# `` heading unless given. Returns (page, missing images).
    """
    if title is None:
        m = re.search(r"^# (.+)$", text, re.M)
        title = m.group(1).strip() if m else "pidac report"
    body, missing = embed_images(markdown_to_html(text), Path(base))
    page = ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{html.escape(title)}</title>\n<style>{_STYLE}</style>\n</head>\n<body>\n"
            f"{body}\n</body>\n</html>\n")
    return page, missing


def write_report_html(md_path, html_path=None) -> Path:
    """Write ``report.html`` beside ``md_path`` (or at ``html_path``), images embedded; returns its path.

    Call it inside the output's temporary folder, after ``report.md`` and the figures are
    written, so that the HTML is moved into place with them.
    """
    md_path = Path(md_path)
    out = Path(html_path) if html_path is not None else md_path.with_suffix(".html")
    page, _ = report_html(md_path.read_text(encoding="utf-8"), md_path.parent)
    out.write_text(page, encoding="utf-8")
    return out
