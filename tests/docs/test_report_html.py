"""report.html: self-contained (every figure a data: URI that decodes to the file's bytes),
tables and headings converted, nothing fetched."""
from __future__ import annotations

import base64
import re

import pytest

pytest.importorskip("markdown")
plt = pytest.importorskip("matplotlib.pyplot")

from pidac.paper.html import report_html, write_report_html  # noqa: E402


def _figure(path):
    fig, ax = plt.subplots(figsize=(2, 1))
    ax.plot([0, 1], [0, 1])
    fig.savefig(path)
    plt.close(fig)


def test_report_html_embeds_every_figure(tmp_path):
    (tmp_path / "fig7").mkdir()
    _figure(tmp_path / "fig7" / "error.png")
    _figure(tmp_path / "experiment-joint2.png")
    md = ("# pidac: reproduction\n\n## Verdicts at a glance\n\n| claim | holds |\n|---|---|\n| 1 | **yes** |\n\n"
          "![fig7](fig7/error.png)\n\n[the figure](fig7/error.png)\n\n![experiment](experiment-joint2.png)\n\nText with `code` & <b>.\n")
    (tmp_path / "report.md").write_text(md)
    out = write_report_html(tmp_path / "report.md")
    assert out == tmp_path / "report.html"
    page = out.read_text()
    assert page.startswith("<!DOCTYPE html>") and "<title>pidac: reproduction</title>" in page
    assert "<table>" in page and "<td><strong>yes</strong></td>" in page
    srcs = re.findall(r'<img [^>]*src="([^"]+)"', page)
    assert len(srcs) == 2
    for src, f in zip(srcs, ["fig7/error.png", "experiment-joint2.png"]):
        head, data = src.split(",", 1)
        assert head == "data:image/png;base64"
        assert base64.b64decode(data) == (tmp_path / f).read_bytes()
    link = re.search(r'<a href="([^"]+)">the figure</a>', page).group(1)
    assert base64.b64decode(link.split(",", 1)[1]) == (tmp_path / "fig7/error.png").read_bytes()
    # offline: no reference to another file or the network
    assert not re.search(r'(src|href)="(?!data:)', page)


def test_missing_figure_is_reported_and_left_as_a_link(tmp_path):
    page, missing = report_html("# r\n\n![x](nope.png)\n", tmp_path)
    assert missing == ["nope.png"]
    assert 'src="nope.png"' in page


def test_real_reproduce_markdown_converts(tmp_path):
    # the report's own constructs: a numbered section, a table with pipes in cells' code, µ and ±
    md = "## 3. Readings of Eq. 1\n\n| reading | RMS [mrad] |\n|---|---|\n| `memory = \"applied\"` | 0.63 ± 0.01 µ |\n"
    page, missing = report_html(md, tmp_path, title="t")
    assert not missing
    assert "<h2>3. Readings of Eq. 1</h2>" in page
    assert "<code>memory = \"applied\"</code>" in page and "0.63 ± 0.01 µ" in page
