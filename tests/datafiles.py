"""Where the tests find map files: ``tests/data`` in the repository, else ``../shared/data``.

``tests/data`` holds the maps whose licences allow copying them into the repository (see
``tests/data/README.md``); the GPL ones (``ros/f1tenth_spa``, every MovingAI map) exist only
in the shared data folder beside the repository. A test that needs a file neither place has
is skipped with a reason naming the folder it looked in, never silently and never through an
empty parameter list: parametrise over the fixed name lists below, then call
:func:`data_path` inside the test (or use the ``data_file`` fixture of ``conftest.py``).
"""

from __future__ import annotations

from pathlib import Path

import pytest

#: Maps copied into the repository (always present in a clone).
REPO_DATA = Path(__file__).resolve().parent / "data"
#: The shared data folder beside the repository (present on the development machine).
SHARED_DATA = Path(__file__).resolve().parents[2] / "shared" / "data"

#: Every ROS map of the shared data (stems of ``ros/<stem>.yaml``).
ROS_MAPS = (
    "aws_small_house",
    "f1tenth_spa",
    "mit_stata_basement",
    "nav2_depot",
    "nav2_warehouse",
    "turtlebot3_world",
    "willow-2010-02-18-0.10",
)
#: Every MovingAI map of the shared data (stems of ``movingai/<stem>.map``).
MOVINGAI_MAPS = (
    "16room_000",
    "AR0011SR",
    "Aurora",
    "arena",
    "brc202d",
    "den520d",
    "orz900d",
    "random512-20-0",
)
OCTOMAP = "octomap/geb079.bt"


def find_data(relative: str) -> Path | None:
    """The file ``relative`` (e.g. ``"ros/willow-2010-02-18-0.10.yaml"``), or None."""
    for folder in (REPO_DATA, SHARED_DATA):
        candidate = folder / relative
        if candidate.is_file():
            return candidate
    return None


def data_path(relative: str) -> Path:
    """The file ``relative`` from ``tests/data`` or the shared data; skip the test if neither.

    The skip reason names the shared data folder, so a run without it says what it missed.
    """
    found = find_data(relative)
    if found is None:
        if not SHARED_DATA.is_dir():
            where = f"the shared data folder {SHARED_DATA} is absent (GPL-licensed maps live only there)"
        else:
            where = f"in neither {REPO_DATA} nor the shared data folder {SHARED_DATA}"
        pytest.skip(f"{relative}: {where}")
    return found


def ros_yaml(stem: str) -> Path:
    """``ros/<stem>.yaml`` (see :func:`data_path`)."""
    return data_path(f"ros/{stem}.yaml")


def movingai_map(stem: str) -> Path:
    """``movingai/<stem>.map`` (see :func:`data_path`)."""
    return data_path(f"movingai/{stem}.map")
