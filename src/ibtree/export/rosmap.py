"""ROS map_server maps out: the abstraction at full resolution as YAML + PGM."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.abstraction import Abstraction
from ..errors import InputError
from ..io.frame import Frame, cell_frame
from .encoding import require_2d
from .staging import StagedOutputs

__all__ = ["ROS_RAW_UNKNOWN", "ros_map_image", "ros_map_yaml", "ros_percent", "write_ros_map"]


#: Pixel value of an unknown cell in a ``mode: raw`` map (int8 -1 in the OccupancyGrid).
ROS_RAW_UNKNOWN = 255


def ros_map_image(abstraction: Abstraction, frame: Frame | None = None) -> np.ndarray:
    """Full-resolution ``mode: raw`` map_server pixels of a 2-D binary abstraction.

    Parameters
    ----------
    abstraction : Abstraction
        2-D, K = 2.
    frame : Frame, optional
        Where the grid lies (default the abstraction's own); only its axis convention
        matters here.

    Returns
    -------
    pixels : ndarray of uint8, shape (height, width)
        Image order (row 0 = top). Every unknown cell (:attr:`~ibtree.core.abstraction.
        Abstraction.known` False) holds 255 (unknown, -1 in the message), and no known cell
        does: a known cell holds its leaf's occupancy in percent, ``round(100 * p)`` with
        ``p`` the leaf's :attr:`~ibtree.core.abstraction.Abstraction.p_y_given_t_display`
        (``p(y=1|t)``, or the mean of the leaf's known cells where ``p(t) = 0``), 0 to 100,
        the value an OccupancyGrid message carries.

    Examples
    --------
    >>> import ibtree
    >>> tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy([[0.0, 0.5, 1.0]]), 10)
    >>> ros_map_image(tree).tolist()
    [[0, 50, 100]]
    """
    require_2d(abstraction, "a ROS map")
    if abstraction.p_y_given_t.shape[1] != 2:
        raise InputError(
            f"a ROS map holds occupancy (K = 2); this map has K = {abstraction.p_y_given_t.shape[1]} classes"
        )
    if frame is None:
        frame = abstraction.frame
    # A leaf without any value has no known cell: its cells are all set to 255 below.
    leaf_pixels = ros_percent(abstraction.p_y_given_t_display[:, 1])
    pixels = leaf_pixels[abstraction.encoder]
    pixels[~abstraction.known] = ROS_RAW_UNKNOWN
    if frame is not None and not frame.image_rows:
        pixels = pixels.T[::-1]  # array axes (x, y) -> image rows from the top, columns along x
    return np.ascontiguousarray(pixels)


def ros_percent(occupied: np.ndarray) -> np.ndarray:
    """A ``mode: raw`` pixel per leaf: ``round(100 * p(y=1|t))``, 0 to 100 (NaN: 0), uint8.

    >>> ros_percent(np.array([0.0, 0.004, 0.5, 1.0, np.nan])).tolist()
    [0, 0, 50, 100, 0]
    """
    percent = np.rint(100.0 * np.nan_to_num(occupied, nan=0.0))
    return np.clip(percent, 0, 100).astype(np.uint8)


def ros_map_yaml(image_name: str, frame: Frame) -> str:
    """The map_server YAML of a ``mode: raw`` map whose image is ``image_name`` (see
    :func:`write_ros_map`)."""
    if len(frame.origin) != 2:
        raise InputError(f"frame: a ROS map needs a 2-D frame, got {len(frame.origin)}-D")
    origin = [float(frame.origin[0]), float(frame.origin[1]), float(frame.yaw)]
    return (
        f"image: {image_name}\n"
        "mode: raw\n"
        f"resolution: {float(frame.resolution)!r}\n"
        f"origin: [{origin[0]!r}, {origin[1]!r}, {origin[2]!r}]\n"
        "negate: 0\n"
        "occupied_thresh: 0.65\n"
        "free_thresh: 0.196\n"
    )


def write_ros_map(staged: StagedOutputs, target, abstraction: Abstraction, frame: Frame | None = None) -> Path:
    """Stage a map_server map: ``target`` (YAML) and a PGM of the same stem beside it.

    The map is written in ``mode: raw`` (ROS 1 map_server and nav2 alike): every pixel is
    the cell's occupancy in percent (:func:`ros_map_image`), 255 for unknown, which is
    exactly what map_server puts in its OccupancyGrid message. So nothing is lost that the
    message could hold: ``p(y=1|t)`` to whole percent (the message's own precision) and the
    unknown cells (exactly those the input did not know), which trinary mode would merge
    with free or occupied space and scale mode can only mark with an alpha channel that PGM
    does not have.
    ``negate`` and the thresholds are written because map_server requires them; raw mode
    ignores them. Viewed as a picture the PGM is dark (0 to 100 of 255). Without a frame the
    map gets resolution 1 and origin ``[0, 0, 0]``.

    Parameters
    ----------
    staged : StagedOutputs
        The output set the YAML and PGM join.
    target : str or Path
        The ``.yaml`` (or ``.yml``) file; the PGM goes beside it with the same stem.
    abstraction : Abstraction
        A 2-D binary (K = 2) abstraction.
    frame : Frame, optional
        The map frame (resolution, origin, yaw) of the input map.

    Returns
    -------
    Path
        The image's target path.
    """
    target = Path(target)
    if target.suffix.lower() not in (".yaml", ".yml"):
        raise InputError(f"{target}: a ROS map is written as a .yaml file (its image goes beside it)")
    pixels = ros_map_image(abstraction, frame)
    if frame is None:
        frame = abstraction.frame
    if frame is None:
        frame = cell_frame(abstraction.shape)
    image_target = target.with_suffix(".pgm")
    text = ros_map_yaml(image_target.name, frame)
    from PIL import Image

    Image.fromarray(pixels).save(staged.path_for(image_target), format="PPM")
    staged.path_for(target).write_text(text, encoding="utf-8")
    return image_target
