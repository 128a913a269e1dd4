"""``ibtree view`` (``ibtree/cli/view.py``) with several variables on the command line."""

from __future__ import annotations

import json
import re

import numpy as np

from cliutil import run
from handmade import parse_page


def as_classes(p):
    return np.stack([1.0 - p, p], axis=-1)


def test_view_command_several_variables_names_them_on_the_page(tmp_path, capsys):
    rng = np.random.default_rng(2)
    zone = np.zeros((16, 16))
    zone[3:11, 5:14] = 1.0
    arrays = {
        "occupancy": as_classes((rng.random((16, 16)) < 0.3).astype(float)),
        "terrain": np.kron(rng.dirichlet(np.ones(3), size=(4, 4)), np.ones((4, 4, 1))),
        "people": as_classes(zone),
    }
    path = tmp_path / "three.npz"
    np.savez(path, **arrays)
    out = tmp_path / "view.html"
    options = ["--relevant", "occupancy", "--relevant", "terrain=0.5", "--private", "people=0.4"]
    code, stdout, err = run(["view", path, *options, "--out", out], capsys)
    assert code == 0, err
    page = out.read_text(encoding="utf-8")
    assert parse_page(page).policy.startswith("default-src 'none'")
    meta = json.loads(re.search(r'<script type="application/json" id="ibtree-meta">(.*?)</script>', page).group(1))
    assert [(v["name"], v["role"], v["weight"]) for v in meta["variables"]] == [
        ("occupancy", "relevant", 1.0),
        ("terrain", "relevant", 0.5),
        ("people", "private", 0.4),
    ]
    assert len(meta["layers"]) == 5
    # Without the options the map would need to be one occupancy array: a .npz of several
    # arrays names them.
    code, _, err = run(["view", path, "--out", tmp_path / "one.html"], capsys)
    assert code == 2 and err.count("\n") == 1
