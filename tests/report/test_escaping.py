"""Map names, YAML fields and file names are text in every HTML page ibtree writes: a name
holding ``<script>``, quotes or ``</textarea>`` adds no element, ends no element early and
comes back as the same text; the pages keep ``default-src 'none'``."""

from __future__ import annotations

import html.parser
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from ibtree.core.problem import Problem
from ibtree.report.page import REPORT_POLICY
from ibtree.report.viewer import script_json, viewer_html

HOSTILE = [
    '<script>alert("x")</script>',
    "</textarea><img src=x onerror=alert(1)>",
    "\" onmouseover='alert(1)' x=\"",
    "{{SCRIPT}}{{META}}",
    "<!--<script>",
    "a&amp;b & </title>",
]


class _Elements(html.parser.HTMLParser):
    """Start tags, the text of <title> and <h1>, and the CSP meta content of a page."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.tags = []
        self.texts = {}
        self.policy = None
        self._open = None

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        attributes = dict(attrs)
        if tag == "meta" and attributes.get("http-equiv") == "Content-Security-Policy":
            self.policy = attributes.get("content")
        self._open = tag if tag in ("title", "h1") else None

    def handle_data(self, data):
        if self._open:
            self.texts[self._open] = self.texts.get(self._open, "") + data

    def handle_endtag(self, tag):
        self._open = None


def _parse(page: str) -> _Elements:
    parser = _Elements()
    parser.feed(page)
    return parser


@pytest.fixture(scope="module")
def plain_viewer():
    return _parse(viewer_html(Problem.from_occupancy([[0.0, 1.0], [0.5, 0.0]]), title="plain", source="plain"))


@pytest.mark.parametrize("name", HOSTILE)
def test_viewer_title_and_source_stay_text(name, plain_viewer):
    page = viewer_html(Problem.from_occupancy([[0.0, 1.0], [0.5, 0.0]]), title=name, source=name)
    elements = _parse(page)
    assert elements.tags == plain_viewer.tags  # no element added or lost
    assert elements.texts["title"] == name and elements.texts["h1"] == name
    assert elements.policy == plain_viewer.policy and elements.policy.startswith("default-src 'none'")
    for fragment in ("<script>alert", "</textarea><img"):
        assert fragment not in page


@pytest.mark.parametrize("text", HOSTILE)
def test_script_json_reads_back_and_holds_no_markup(text):
    encoded = script_json({"title": text})
    assert "<" not in encoded and ">" not in encoded and "&" not in encoded
    import json

    assert json.loads(encoded) == {"title": text}


def _sweep_report(tmp_path, name):
    folder = tmp_path / "maps"
    folder.mkdir()
    image = folder / f"{name}.pgm"
    Image.fromarray((np.arange(64).reshape(8, 8) * 4).astype(np.uint8)).save(image)
    (folder / "map.yaml").write_text(
        f"image: '{image.name.replace(chr(39), chr(39) * 2)}'\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    target = folder / f"{name}.yaml"
    target.write_text((folder / "map.yaml").read_text())
    out = tmp_path / "report"
    finished = subprocess.run(
        [
            sys.executable,
            "-m",
            "ibtree",
            "sweep",
            str(target),
            "--betas",
            "1:100:3",
            "--render",
            "10",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert finished.returncode == 0, finished.stderr[-2000:]
    return out / "report.html"


@pytest.mark.parametrize("name", ["<script>alert(1)<\\script>", "q'\"uote<\\textarea>"])
def test_sweep_report_escapes_file_names_and_keeps_its_policy(tmp_path, name):
    # File names cannot hold "/": the closing tag uses a backslash, as a hostile name would.
    page = _sweep_report(tmp_path, name).read_text(encoding="utf-8")
    elements = _parse(page)
    assert "script" not in elements.tags and "textarea" not in elements.tags
    assert name in elements.texts["title"] and name in elements.texts["h1"]
    assert elements.policy == REPORT_POLICY and REPORT_POLICY.startswith("default-src 'none'")
    assert name not in page  # only its escaped form is in the page


def test_view_page_escapes_the_map_file_name(tmp_path):
    name = "<script>alert(1)<\\script>&\"'"
    source = tmp_path / f"{name}.npy"
    np.save(source, np.array([[0.0, 1.0], [0.5, 0.0]]))
    out = tmp_path / "view.html"
    finished = subprocess.run(
        [sys.executable, "-m", "ibtree", "view", str(source), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert finished.returncode == 0, finished.stderr[-2000:]
    page = out.read_text(encoding="utf-8")
    elements = _parse(page)
    assert elements.tags.count("script") == page.count("</script>")  # every script is ours
    assert name in elements.texts["title"]
    assert name not in page and "<script>alert" not in page
    assert elements.policy.startswith("default-src 'none'")
