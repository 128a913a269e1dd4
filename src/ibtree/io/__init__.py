"""Maps in: files to validated arrays, one module per format. Knows nothing of trees.

Every reader returns a :class:`MapData` (arrays plus, where the format has one, a map frame)
or raises :class:`~ibtree.InputError` with a one-line message; :func:`read_map` chooses the
reader by file extension (see :mod:`ibtree.io.read` for the formats and what they keep).
:class:`Frame` maps array indices to map-frame metres. Maps past memory are read window by
window through :mod:`ibtree.io.rasters`.
"""

from ..lazy import lazy_exports

_EXPORTS = {
    ".arrays": ("read_array", "read_image", "read_npy", "read_npz", "read_npz_variables"),
    ".frame": ("Frame", "cell_frame"),
    ".mapdata": ("UNKNOWN_POLICIES", "MapData", "check_unknown"),
    ".movingai": ("movingai_variables", "read_movingai"),
    ".octomap": ("read_octomap",),
    ".read": ("READERS", "read_map"),
    ".ros": ("read_ros_map",),
    ".scenarios": ("ScenarioSet", "read_scenarios"),
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

__all__ = [
    "MapData",
    "Frame",
    "READERS",
    "ScenarioSet",
    "UNKNOWN_POLICIES",
    "cell_frame",
    "check_unknown",
    "movingai_variables",
    "read_array",
    "read_image",
    "read_map",
    "read_movingai",
    "read_npy",
    "read_npz",
    "read_npz_variables",
    "read_octomap",
    "read_ros_map",
    "read_scenarios",
]
