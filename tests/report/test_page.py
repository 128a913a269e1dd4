"""The HTML report: every file written and referenced, all or nothing, names escaped under its
content policy (``ibtree/report/page.py``)."""

from __future__ import annotations

import math
import subprocess
import sys
from html.parser import HTMLParser

import numpy as np
import pytest
from PIL import Image

import ibtree
from handmade import assert_nontrivial_png, parse_page
from ibtree.report import page
from ibtree.report.page import REPORT_POLICY, write_report
from ibtree.report.runs import ReportRun
from ibtree.report.sweep import exact_curves


class References(HTMLParser):
    """Every ``img src`` and ``a href`` of a page."""

    def __init__(self):
        super().__init__()
        self.images: list[str] = []
        self.links: list[str] = []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "img":
            self.images.append(attrs["src"])
        elif tag == "a":
            self.links.append(attrs["href"])


def references(path) -> References:
    parser = References()
    parser.feed(path.read_text(encoding="utf-8"))
    return parser


def test_write_report_writes_every_file_and_the_page_references_each(small_sweep, tmp_path):
    prior = np.ones(small_sweep.levels.problem.shape)
    run = ReportRun(
        sweep=small_sweep,
        slug="uniform",
        title="Uniform",
        render_betas=(1000.0, 10000.0),
        prior=prior,
        prior_mean=(5.0, 5.0),
        exact=exact_curves(small_sweep.levels),
    )
    rgb = ibtree.render_image(ibtree.q_tree_search(small_sweep.levels, math.inf), borders=False)
    seen = []
    written = write_report(tmp_path, [run], map_rgb=rgb, title="T", intro="I", on_file=seen.append)
    names = sorted(path.name for path in tmp_path.iterdir())
    assert names == sorted(path.name for path in written) == sorted(seen)
    assert written[-1].name == "report.html"
    page = references(tmp_path / "report.html")
    figures = {name for name in names if name.endswith(".png")}
    assert figures == set(page.images)
    assert "sweep.csv" in page.links
    assert len(figures) == 1 + 1 + 3 + 2 * 2
    for name in figures:
        assert_nontrivial_png(tmp_path / name, min_bytes=500)


def test_write_report_is_all_or_nothing(small_sweep, tmp_path, monkeypatch):
    run = ReportRun(sweep=small_sweep, slug="uniform", title="Uniform", render_betas=(10.0,))
    rgb = ibtree.render_image(ibtree.q_tree_search(small_sweep.levels, math.inf), borders=False)
    calls = []
    original = page.save_figure

    def failing(figure, target):
        calls.append(target)
        if len(calls) == 3:
            raise OSError("disk full")
        original(figure, target)

    monkeypatch.setattr(page, "save_figure", failing)
    with pytest.raises(OSError):
        write_report(tmp_path, [run], map_rgb=rgb, title="T", intro="I")
    assert list(tmp_path.iterdir()) == []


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
    elements = parse_page(page)
    assert "script" not in elements.tags and "textarea" not in elements.tags
    assert name in elements.texts["title"] and name in elements.texts["h1"]
    assert elements.policy == REPORT_POLICY and REPORT_POLICY.startswith("default-src 'none'")
    assert name not in page  # only its escaped form is in the page
