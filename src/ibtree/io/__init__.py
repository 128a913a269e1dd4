"""Maps in: files to validated arrays, one module per format. Knows nothing of trees.

Every reader returns a :class:`MapData` (arrays plus, where the format has one, a map frame)
or raises :class:`~ibtree.InputError` with a one-line message; :func:`read_map` chooses the
reader by file extension (see :mod:`ibtree.io.read` for the formats and what they keep).
:class:`Frame` maps array indices to map-frame metres. Maps past memory are read window by
window through :mod:`ibtree.io.rasters`.
"""

from .arrays import read_array, read_image, read_npy, read_npz, read_npz_variables
from .frame import Frame, cell_frame
from .mapdata import UNKNOWN_POLICIES, MapData, check_unknown
from .movingai import movingai_variables, read_movingai
from .octomap import read_octomap
from .read import READERS, read_map
from .ros import read_ros_map
from .scenarios import ScenarioSet, read_scenarios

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
