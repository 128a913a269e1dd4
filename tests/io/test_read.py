"""``read_map``: the repository data unchanged, and the options every reader shares
(``ibtree/io/read.py``)."""

from __future__ import annotations

from datafiles import REPO_DATA, ROS_MAPS, SHARED_DATA
from handmade import GREYS, one_line_error, write_ros

COPIED_ROS_MAPS = [stem for stem in ROS_MAPS if stem != "f1tenth_spa"]


def test_repository_data_holds_the_permissive_maps_unchanged():
    # A fresh clone has no ../shared: these files must be in the repository, and (where the
    # shared folder exists) byte-identical to it.
    relatives = [f"ros/{stem}.{ext}" for stem in COPIED_ROS_MAPS for ext in ("yaml", "pgm")]
    relatives.append("octomap/geb079.bt")
    for relative in relatives:
        assert (REPO_DATA / relative).is_file(), relative
        if SHARED_DATA.is_dir():
            assert (REPO_DATA / relative).read_bytes() == (SHARED_DATA / relative).read_bytes(), relative
    assert not (REPO_DATA / "ros" / "f1tenth_spa.pgm").exists()  # GPL-3.0: not copied
    assert not (REPO_DATA / "movingai").exists()  # GPL-2.0: not copied


def test_unknown_policy_and_depth_are_checked(tmp_path):
    path = write_ros(tmp_path, GREYS)
    assert "unknown" in one_line_error(path, unknown="maybe")
    assert "--depth" in one_line_error(path, depth=3)
