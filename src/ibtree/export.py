"""Writers: abstractions out as JSON, GeoJSON and ROS maps, all-or-nothing.

Every writer goes through :class:`StagedOutputs`, which writes each file beside its target
under a temporary name and renames them all only when every one was written: a failure
leaves no partial output.

=========================  ==============================================  ============
writer                     content                                         lossless
=========================  ==============================================  ============
:func:`abstraction_document`  leaves, metrics, per-leaf p(t) and p(y|t),     yes
                           known mask, map frame and leaf boxes
:func:`geojson_document`   one Polygon per leaf (2-D), map-frame metres,    the boxes
                           with each leaf's known fraction
:func:`write_ros_map`      full-resolution map_server map (YAML + PGM),     p to 1 %
                           255 exactly on the unknown cells
:func:`plan_document`      a planned path (cells and leaves), its length,  yes
                           budget and timings
=========================  ==============================================  ============

Unknown is not zero weight: every writer writes the cells the input did not know
(:attr:`~ibtree.abstraction.Abstraction.known` False) as unknown, cell by cell, and never a
known cell as unknown, whatever its weight p(x). Values shown for known cells are
:attr:`~ibtree.abstraction.Abstraction.p_y_given_t_display`.

Maps without a metric frame (MovingAI, ``.npy``, plain images) are placed with
:func:`cell_frame`: 1 unit per cell, origin at the lower-left corner of the grid, row 0 at
the top (image order), so GeoJSON and ROS exports are upright.
"""

from __future__ import annotations

import math
import os
import secrets
from pathlib import Path

import numpy as np

from .abstraction import Abstraction
from .errors import InputError
from .frame import Frame
from .path import BetaPath
from .plan import PlanResult

__all__ = [
    "StagedOutputs",
    "abstraction_document",
    "write_abstraction",
    "geojson_document",
    "path_document",
    "plan_document",
    "ros_map_image",
    "write_ros_map",
    "cell_frame",
    "json_number",
    "leaf_table_content",
    "as_json_lists",
    "mask_runs",
    "mask_from_runs",
    "ABSTRACTION_FORMAT",
    "IMAGE_FORMATS",
    "PATH_FORMAT",
    "PLAN_FORMAT",
    "ROS_RAW_UNKNOWN",
]

ABSTRACTION_FORMAT = "ibtree.abstraction/1"
PATH_FORMAT = "ibtree.path/1"
PLAN_FORMAT = "ibtree.plan/1"
#: Image formats :meth:`StagedOutputs.write_indexed_image` writes, by lower-case extension:
#: all lossless (WebP in its lossless mode). JPEG is left out on purpose: it blurs leaf
#: borders and shifts colours, including the unknown colour.
IMAGE_FORMATS = {
    ".png": "PNG",
    ".gif": "GIF",
    ".bmp": "BMP",
    ".tif": "TIFF",
    ".tiff": "TIFF",
    ".webp": "WEBP",
}


def json_number(value: float) -> float | None:
    """A float for JSON: ``None`` for inf or NaN (JSON has no such numbers).

    >>> json_number(1.5), json_number(float("inf"))
    (1.5, None)
    """
    value = float(value)
    return value if math.isfinite(value) else None


def mask_runs(mask: np.ndarray) -> dict | None:
    """A bool mask as run lengths for JSON; ``None`` when every entry is True.

    ``{"encoding": "runs", "order": "C", "first": bool, "runs": [n0, n1, ...]}``: the mask
    flattened in C order is ``n0`` entries equal to ``first``, then ``n1`` of the other
    value, alternating. Maps are mostly large known or unknown regions, so this is short.

    >>> mask_runs(np.array([[True, True], [False, True]]))
    {'encoding': 'runs', 'order': 'C', 'first': True, 'runs': [2, 1, 1]}
    >>> mask_runs(np.ones(3, dtype=bool)) is None
    True
    """
    flat = np.asarray(mask, dtype=bool).reshape(-1)
    if flat.all():
        return None
    starts = np.flatnonzero(np.concatenate([[True], flat[1:] != flat[:-1]]))
    runs = np.diff(np.concatenate([starts, [flat.size]]))
    return {"encoding": "runs", "order": "C", "first": bool(flat[0]), "runs": runs.tolist()}


def mask_from_runs(document: dict | None, shape) -> np.ndarray:
    """The bool mask of :func:`mask_runs` (``None``: all True), a new array of ``shape``.

    Raises :class:`~ibtree.errors.InputError` when the runs do not fill ``shape``.

    >>> mask_from_runs({"encoding": "runs", "order": "C", "first": True, "runs": [2, 1, 1]}, (2, 2)).tolist()
    [[True, True], [False, True]]
    """
    shape = tuple(int(s) for s in shape)
    if document is None:
        return np.ones(shape, dtype=bool)
    try:
        if document.get("encoding") != "runs" or document.get("order", "C") != "C":
            raise ValueError
        runs = np.asarray(document["runs"], dtype=np.int64)
        first = bool(document["first"])
    except (AttributeError, KeyError, TypeError, ValueError):
        raise InputError(f"known: expected run lengths {{'encoding': 'runs', ...}}, got {document!r}") from None
    if runs.ndim != 1 or (runs < 0).any() or int(runs.sum()) != int(np.prod(shape)):
        raise InputError(f"known: the runs cover {int(runs.sum())} cells, the grid has {int(np.prod(shape))}")
    values = (np.arange(runs.size) % 2 == 0) == first
    return np.repeat(values, runs).reshape(shape)


def abstraction_document(abstraction: Abstraction, frame: Frame | None = None, *, extra_metrics=None) -> dict:
    """The ``ibtree.abstraction/1`` JSON document of an abstraction.

    Parameters
    ----------
    abstraction : Abstraction
    frame : Frame, optional
        The map frame of the input (e.g. ``MapData.frame``); default the abstraction's own
        :attr:`~ibtree.abstraction.Abstraction.frame`. With a frame, the document also
        holds ``"frame"`` (:meth:`~ibtree.frame.Frame.to_document`) and ``"leaf_boxes"``.

    Returns
    -------
    dict
        ``{"format", "algorithm", "beta" (None for inf), "shape", "depth", "leaves"
        (sorted rows [level, i0, ...]), "metrics": {I_TX, I_TY, I_XY, H_X, lagrangian,
        n_leaves, n_cells}, "p_t", "p_y_given_t", "p_y_given_t_display", "known"}``,
        measures in bits. ``p_t`` has one number per leaf (same order as ``leaves``);
        ``p_y_given_t`` one row of K numbers per leaf, ``null`` for a leaf without mass;
        ``p_y_given_t_display`` the value writers show for the leaf's known cells
        (:attr:`~ibtree.abstraction.Abstraction.p_y_given_t_display`), ``null`` for a leaf
        with no known cell. ``known`` is the cells' known mask as :func:`mask_runs` (``null``:
        every cell known). With a frame, ``"leaf_boxes"`` has one row per leaf (same order):
        ``[xmin, ymin, xmax, ymax]`` in metres for 2-D maps, ``[xmin, ymin, zmin, xmax,
        ymax, zmax]`` for 3-D, cropped to the grid. :func:`ibtree.load` reads the document
        back into an equal abstraction.
        ``extra_metrics`` (a dict of floats in bits, e.g. ``upper_bound`` and ``gap`` of a
        bit-budget solve, :class:`~ibtree.budget.BudgetResult`) are added to ``"metrics"``.

    Examples
    --------
    >>> import ibtree
    >>> from ibtree.io import Frame
    >>> tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy([[0.0, 1.0]]), 10)
    >>> frame = Frame(0.5, (2.0, 3.0), image_rows=True, shape=(1, 2))
    >>> abstraction_document(tree, frame)["leaf_boxes"]
    [[2.0, 3.0, 2.5, 3.5], [2.5, 3.0, 3.0, 3.5]]
    """
    return as_json_lists(_abstraction_content(abstraction, frame, extra_metrics))


def leaf_table_content(
    *, algorithm, beta, shape, depth, leaves, metrics, p_t, p_y_given_t, p_y_given_t_display, known,
    frame: Frame | None = None, frame_boxes=None,
) -> dict:
    """The fields of an ``ibtree.abstraction/1`` document from a table of leaves, arrays as
    C-ordered arrays (orjson writes them, NaN as ``null``; :func:`as_json_lists` makes lists).

    The one place the document is laid out: :func:`abstraction_document` fills it from an
    :class:`~ibtree.abstraction.Abstraction`, :func:`ibtree.chunked.chunked_document` from a
    solve chunk by chunk. ``known`` is the :func:`mask_runs` of the cells' mask;
    ``frame_boxes`` the leaves' ``(minimum, maximum)`` corners in ``frame`` (with a frame).
    """
    document = {
        "format": ABSTRACTION_FORMAT,
        "algorithm": algorithm,
        "beta": json_number(beta),
        "shape": list(shape),
        "depth": int(depth),
        "leaves": np.ascontiguousarray(leaves, dtype=np.int64),
        "metrics": {key: (int(value) if key.startswith("n_") else float(value)) for key, value in metrics.items()},
        "p_t": np.ascontiguousarray(p_t, dtype=np.float64),
        "p_y_given_t": np.ascontiguousarray(p_y_given_t, dtype=np.float64),
        "p_y_given_t_display": np.ascontiguousarray(p_y_given_t_display, dtype=np.float64),
        "known": known,
    }
    if frame is not None:
        document["frame"] = frame.to_document()
        document["leaf_boxes"] = np.ascontiguousarray(np.hstack(frame_boxes))
    return document


def as_json_lists(document: dict) -> dict:
    """``document`` of :func:`leaf_table_content` with its arrays as Python lists (in place;
    rows of NaN in the ``p(y|t)`` tables become ``None``)."""
    for key in ("leaves", "leaf_boxes", "p_t"):
        if key in document:
            document[key] = document[key].tolist()
    for key in ("p_y_given_t", "p_y_given_t_display"):
        document[key] = [None if math.isnan(row[0]) else row for row in document[key].tolist()]
    return document


def write_abstraction(
    staged: "StagedOutputs", target, abstraction: Abstraction, frame: Frame | None = None, *, extra_metrics=None
) -> None:
    """Stage the :func:`abstraction_document` of ``abstraction`` as a JSON file.

    The same JSON as ``staged.write_json(target, abstraction_document(...))``, but the leaf
    arrays go to the serialiser as arrays, without a detour through Python lists (several
    times faster for maps with tens of thousands of leaves).
    """
    staged.write_json(target, _abstraction_content(abstraction, frame, extra_metrics))


def _abstraction_content(abstraction: Abstraction, frame: Frame | None, extra_metrics=None) -> dict:
    """:func:`abstraction_document` with ``leaves``, ``leaf_boxes``, ``p_t`` and the
    ``p(y|t)`` tables as C-ordered arrays (orjson writes a NaN as ``null``; NaN only fills
    whole rows here)."""
    if frame is None:
        frame = abstraction.frame
    document = leaf_table_content(
        algorithm=abstraction.algorithm, beta=abstraction.beta, shape=abstraction.shape,
        depth=abstraction.depth, leaves=abstraction.leaves, metrics=abstraction.metrics,
        p_t=abstraction.p_t, p_y_given_t=abstraction.p_y_given_t,
        p_y_given_t_display=abstraction.p_y_given_t_display, known=mask_runs(abstraction.known),
        frame=frame, frame_boxes=None if frame is None else _leaf_boxes_in_frame(abstraction, frame),
    )
    for key, value in (extra_metrics or {}).items():
        document["metrics"][key] = float(value)
    return document


def path_document(path: BetaPath) -> dict:
    """The ``ibtree.path/1`` JSON document of a :class:`~ibtree.path.BetaPath`.

    Parameters
    ----------
    path : BetaPath

    Returns
    -------
    dict
        ``{"format", "algorithm", "shape", "depth", "nodes": [[level, i0, ..., beta_star],
        ...] (every interior node of T_W, level by level; beta_star None: never expanded),
        "breakpoints": [[beta, n_leaves, I_TX, I_TY], ...], "problem": {...}}``, measures in
        bits. ``problem`` holds what the trees are measured on, so that :func:`ibtree.load`
        can rebuild a path whose ``at(beta)`` gives every tree: ``n_classes`` K,
        ``conditional`` (``p(y|x)`` of every cell, class-major ``(K, *shape)`` flattened in C
        order), ``weight`` (``p(x)``, flattened in C order) and ``known`` (:func:`mask_runs`).

    Examples
    --------
    >>> import ibtree
    >>> document = path_document(ibtree.beta_path(ibtree.Problem.from_occupancy([0.0, 1.0])))
    >>> document["nodes"], document["breakpoints"]
    ([[0, 0, 1.0]], [[1.0, 2, 1.0, 1.0]])
    """
    nodes, beta_star = path.node_table()
    values = [None if math.isinf(value) else value for value in beta_star.tolist()]
    return {
        "format": PATH_FORMAT,
        "algorithm": path.algorithm,
        "shape": list(path.shape),
        "depth": path.depth,
        "nodes": [row + [value] for row, value in zip(nodes.tolist(), values)],
        "breakpoints": path.breakpoints.rows(),
        "problem": _problem_content(path.levels.problem),
    }


def plan_document(result: PlanResult, abstraction: Abstraction | None = None) -> dict:
    """The ``ibtree.plan/1`` JSON document of a :class:`~ibtree.plan.PlanResult`.

    Parameters
    ----------
    result : PlanResult
        A plan (:meth:`~ibtree.plan.Planner.plan` or :func:`~ibtree.plan.plan`).
    abstraction : Abstraction, optional
        The abstraction it was planned on; when given, the document says which search chose
        it and what it keeps.

    Returns
    -------
    dict
        Keys in this order:

        * ``format``: ``"ibtree.plan/1"``;
        * ``start``, ``goal``: cells ``[row, column]``;
        * ``found``: whether the goal is reachable;
        * ``length``: length of the path (moves 1 straight, sqrt(2) diagonal), None when
          not found;
        * ``cells``: the path on the full grid, ``[[row, column], ...]`` from start to goal
          (empty when not found);
        * ``abstract``: ``{"leaves": [...], "length": ...}``, the abstract path's leaf
          numbers and its length in the leaf graph (None when the leaf graph holds no path);
        * ``n_leaves``, ``beta``: the abstraction's leaf count and beta (None for inf, and
          for a hard-budget tree, which no beta chose);
        * ``corridor_cells``, ``fallback``: cells of the last corridor searched, and whether
          the whole grid was;
        * ``timing``: seconds, ``{"abstract_s", "refine_s", "total_s"}``;
        * ``abstraction`` (only with ``abstraction``): ``{"algorithm", "I_TY", "I_TX"}``,
          measures in bits.

        No NaN or inf (see :func:`json_number`).

    Examples
    --------
    >>> import ibtree
    >>> occupancy = np.array([[0.0, 1.0], [0.0, 0.0]])
    >>> tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), float("inf"))
    >>> result = ibtree.plan(tree, (0, 0), (1, 1), traversable=occupancy == 0)
    >>> document = plan_document(result, tree)
    >>> document["cells"], document["length"], document["beta"], document["abstraction"]["algorithm"]
    ([[0, 0], [1, 0], [1, 1]], 2.0, None, 'qtree')
    """
    document = {
        "format": PLAN_FORMAT,
        "start": list(result.start),
        "goal": list(result.goal),
        "found": result.found,
        "length": json_number(result.length),
        "cells": result.cells.tolist(),
        "abstract": {"leaves": result.abstract_leaves.tolist(), "length": json_number(result.abstract_length)},
        "n_leaves": result.n_leaves,
        "beta": json_number(result.beta),
        "corridor_cells": result.corridor_cells,
        "fallback": result.fallback,
        "timing": {f"{name}_s": value for name, value in result.timing.items()},
    }
    if abstraction is not None:
        document["abstraction"] = {
            "algorithm": abstraction.algorithm, "I_TY": float(abstraction.I_TY), "I_TX": float(abstraction.I_TX),
        }
    return document


def _problem_content(problem) -> dict:
    """The ``problem`` member of :func:`path_document` (plain lists)."""
    return {
        "n_classes": int(problem.n_classes),
        "conditional": problem.conditional.reshape(-1).tolist(),
        "weight": problem.weight.reshape(-1).tolist(),
        "known": mask_runs(problem.known),
    }


def cell_frame(shape) -> Frame:
    """The frame of a map without one: unit cells, image order, origin at the lower left.

    >>> cell_frame((3, 4)).boxes([[0, 0]], [[1, 1]])[0].tolist()   # the top-left cell
    [[0.0, 2.0]]
    """
    shape = tuple(int(s) for s in shape)
    return Frame(1.0, (0.0, 0.0), image_rows=True, shape=shape)


def _leaf_boxes_in_frame(abstraction: Abstraction, frame: Frame) -> tuple[np.ndarray, np.ndarray]:
    if len(frame.origin) != abstraction.ndim:
        raise InputError(
            f"frame: {len(frame.origin)}-D frame for a {abstraction.ndim}-D abstraction"
        )
    if frame.image_rows and tuple(frame.shape or ()) != tuple(abstraction.shape):
        raise InputError(f"frame: made for shape {frame.shape}, the abstraction has {abstraction.shape}")
    lower, upper = abstraction.leaf_boxes()
    return frame.boxes(lower, upper)


def _require_2d(abstraction: Abstraction, what: str) -> None:
    if abstraction.ndim != 2:
        raise InputError(f"{what} needs a 2-D map; this one has {abstraction.ndim} dimensions")


def geojson_document(abstraction: Abstraction, frame: Frame | None = None) -> dict:
    """A GeoJSON FeatureCollection with one Polygon per leaf of a 2-D abstraction.

    Parameters
    ----------
    abstraction : Abstraction
        A 2-D abstraction.
    frame : Frame, optional
        Map frame; default the abstraction's own, else :func:`cell_frame` (coordinates in
        cells, y up, row 0 at top).

    Returns
    -------
    dict
        ``{"type": "FeatureCollection", "features": [...], "ibtree": {...}}``. Feature ``j``
        is leaf ``j``: its box as a closed counter-clockwise ring
        ``[[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax], [xmin, ymin]]`` and
        properties ``level``, ``p_occupied`` (the value shown for the leaf's known cells,
        :attr:`~ibtree.abstraction.Abstraction.p_y_given_t_display`, ``p(y=1|t)`` where
        ``p(t) > 0``; None when no cell of the leaf is known), ``p_t``, ``known_fraction``
        (the share of the leaf's cells that are known, 0 to 1) and ``unknown`` (True exactly
        when no cell of the leaf is known). K > 2 maps give ``p_y`` (the list) instead of
        ``p_occupied``. A polygon cannot say which of its cells are unknown: a leaf with
        ``0 < known_fraction < 1`` mixes both (the ROS map and the JSON mask are per cell).
        The foreign member ``"ibtree"`` records the frame and units.

    Notes
    -----
    Coordinates are planar map-frame metres (cells without a frame), not the WGS 84
    longitude and latitude RFC 7946 assumes; GIS viewers (QGIS) draw them as given in an
    unspecified planar CRS. The map's yaw is not applied.

    Examples
    --------
    >>> import ibtree
    >>> tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy([[0.0, 1.0]]), 10)
    >>> feature = geojson_document(tree)["features"][1]
    >>> feature["geometry"]["coordinates"]
    [[[1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [1.0, 0.0]]]
    >>> feature["properties"]
    {'level': 1, 'p_occupied': 1.0, 'p_t': 0.5, 'known_fraction': 1.0, 'unknown': False}
    """
    _require_2d(abstraction, "GeoJSON")
    units = "m"
    if frame is None:
        frame = abstraction.frame
    if frame is None:
        frame = cell_frame(abstraction.shape)
        units = "cells"
    minimum, maximum = _leaf_boxes_in_frame(abstraction, frame)
    x0, y0 = minimum[:, 0].tolist(), minimum[:, 1].tolist()
    x1, y1 = maximum[:, 0].tolist(), maximum[:, 1].tolist()
    levels = abstraction.leaves[:, 0].tolist()
    p_t = abstraction.p_t.tolist()
    binary = abstraction.p_y_given_t.shape[1] == 2
    conditional = abstraction.p_y_given_t_display
    known_cells = abstraction.leaf_known_cells
    fraction = (known_cells / abstraction.leaf_cells).tolist()
    unknown = (known_cells == 0).tolist()
    if binary:
        occupied = [None if math.isnan(v) else v for v in conditional[:, 1].tolist()]
    else:
        rows = conditional.tolist()
        classes = [None if math.isnan(row[0]) else row for row in rows]
    features = []
    for j in range(abstraction.n_leaves):
        properties = {"level": levels[j]}
        if binary:
            properties["p_occupied"] = occupied[j]
        else:
            properties["p_y"] = classes[j]
        properties["p_t"] = p_t[j]
        properties["known_fraction"] = fraction[j]
        properties["unknown"] = unknown[j]
        ring = [[x0[j], y0[j]], [x1[j], y0[j]], [x1[j], y1[j]], [x0[j], y1[j]], [x0[j], y0[j]]]
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "Polygon", "coordinates": [ring]},
                "properties": properties,
            }
        )
    return {
        "type": "FeatureCollection",
        "features": features,
        "ibtree": {"format": ABSTRACTION_FORMAT, "units": units, "frame": frame.to_document()},
    }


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
        Image order (row 0 = top). Every unknown cell (:attr:`~ibtree.abstraction.
        Abstraction.known` False) holds 255 (unknown, -1 in the message), and no known cell
        does: a known cell holds its leaf's occupancy in percent, ``round(100 * p)`` with
        ``p`` the leaf's :attr:`~ibtree.abstraction.Abstraction.p_y_given_t_display`
        (``p(y=1|t)``, or the mean of the leaf's known cells where ``p(t) = 0``), 0 to 100,
        the value an OccupancyGrid message carries.

    Examples
    --------
    >>> import ibtree
    >>> tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy([[0.0, 0.5, 1.0]]), 10)
    >>> ros_map_image(tree).tolist()
    [[0, 50, 100]]
    """
    _require_2d(abstraction, "a ROS map")
    if abstraction.p_y_given_t.shape[1] != 2:
        raise InputError(
            f"a ROS map holds occupancy (K = 2); this map has K = {abstraction.p_y_given_t.shape[1]} classes"
        )
    if frame is None:
        frame = abstraction.frame
    occupied = abstraction.p_y_given_t_display[:, 1]
    # A leaf without any value has no known cell: its cells are all set to 255 below.
    percent = np.rint(100.0 * np.nan_to_num(occupied, nan=0.0))
    leaf_pixels = np.clip(percent, 0, 100).astype(np.uint8)
    pixels = leaf_pixels[abstraction.encoder]
    pixels[~abstraction.known] = ROS_RAW_UNKNOWN
    if frame is not None and not frame.image_rows:
        pixels = pixels.T[::-1]  # array axes (x, y) -> image rows from the top, columns along x
    return np.ascontiguousarray(pixels)


def write_ros_map(staged: "StagedOutputs", target, abstraction: Abstraction, frame: Frame | None = None) -> Path:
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
    if len(frame.origin) != 2:
        raise InputError(f"frame: a ROS map needs a 2-D frame, got {len(frame.origin)}-D")
    image_target = target.with_suffix(".pgm")
    origin = [float(frame.origin[0]), float(frame.origin[1]), float(frame.yaw)]
    text = (
        f"image: {image_target.name}\n"
        "mode: raw\n"
        f"resolution: {float(frame.resolution)!r}\n"
        f"origin: [{origin[0]!r}, {origin[1]!r}, {origin[2]!r}]\n"
        "negate: 0\n"
        "occupied_thresh: 0.65\n"
        "free_thresh: 0.196\n"
    )
    from PIL import Image

    Image.fromarray(pixels).save(staged.path_for(image_target), format="PPM")
    staged.path_for(target).write_text(text, encoding="utf-8")
    return image_target


class StagedOutputs:
    """Write several files all-or-nothing.

    Use as a context manager; :meth:`path_for` gives a temporary path beside each target.
    On a clean exit every temporary file is renamed onto its target; on an exception all of
    them are deleted and no target is touched.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> with StagedOutputs() as staged:
    ...     _ = staged.path_for(folder / "a.txt").write_text("hello")
    >>> (folder / "a.txt").read_text()
    'hello'
    """

    def __init__(self) -> None:
        self._pending: list[tuple[Path, Path]] = []

    def path_for(self, target) -> Path:
        """A fresh temporary path in ``target``'s folder, renamed onto it on success."""
        target = Path(target)
        folder = target.parent if str(target.parent) else Path(".")
        if not folder.is_dir():
            raise InputError(f"{target}: cannot write: folder {str(folder)!r} does not exist")
        if target.is_dir():
            raise InputError(f"{target}: cannot write: it is a folder")
        resolved = target.resolve()
        if any(other.resolve() == resolved for _temporary, other in self._pending):
            raise InputError(f"{target}: two outputs would be written to the same file")
        temporary = _new_file_beside(folder, target.name)
        self._pending.append((temporary, target))
        return temporary

    def write_json(self, target, document: dict) -> None:
        """Stage a JSON document.

        Serialised with orjson, some 30 times faster than the standard library on documents
        with tens of thousands of leaves; its output is the same JSON (shortest round-trip
        floats). C-contiguous numpy arrays may stand in for lists. The documents of this
        module hold no NaN or inf (see :func:`json_number`).
        """
        import orjson

        options = orjson.OPT_APPEND_NEWLINE | orjson.OPT_SERIALIZE_NUMPY
        self.path_for(target).write_bytes(orjson.dumps(document, option=options))

    def write_indexed_png(self, target, indices: np.ndarray, palette: np.ndarray) -> None:
        """Stage the image ``palette[indices]`` as PNG: a palette PNG when ``indices`` is uint8.

        Parameters
        ----------
        indices : ndarray of uint8 or int, shape (rows, columns)
        palette : ndarray of uint8, shape (n_colours, 3)
            At most 256 colours for a palette PNG; otherwise an RGB PNG is written.
        """
        from PIL import Image

        if indices.dtype != np.uint8 or palette.shape[0] > 256:
            self.write_png(target, palette[indices])
            return
        rows, columns = indices.shape
        image = Image.frombytes("P", (columns, rows), np.ascontiguousarray(indices).tobytes())
        image.putpalette(np.ascontiguousarray(palette, dtype=np.uint8).tobytes())
        image.save(self.path_for(target), format="PNG", compress_level=_PNG_COMPRESSION)

    def write_indexed_image(self, target, indices: np.ndarray, palette: np.ndarray, *, image_format: str | None = None) -> None:
        """Stage ``palette[indices]`` in the format of ``target``'s extension (:data:`IMAGE_FORMATS`).

        PNG goes through :meth:`write_indexed_png`. GIF is a palette format only (at most 256
        colours, else :class:`InputError`: it would quantise colours); the others are written
        as RGB (WebP losslessly).
        """
        from PIL import Image, features

        target = Path(target)
        if image_format is None:
            image_format = IMAGE_FORMATS.get(target.suffix.lower())
        if image_format not in IMAGE_FORMATS.values():
            raise InputError(f"{target}: cannot write {target.suffix or '(no extension)'!r} images; use one of {', '.join(sorted(IMAGE_FORMATS))}")
        if image_format == "PNG":
            self.write_indexed_png(target, indices, palette)
            return
        if image_format == "WEBP" and not features.check("webp"):
            raise InputError(f"{target}: this Pillow was built without WebP; use .png")
        if image_format == "GIF":
            if indices.dtype != np.uint8 or palette.shape[0] > 256:
                raise InputError(f"{target}: GIF holds at most 256 colours; this rendering has {palette.shape[0]} (use .png)")
            rows, columns = indices.shape
            image = Image.frombytes("P", (columns, rows), np.ascontiguousarray(indices).tobytes())
            image.putpalette(np.ascontiguousarray(palette, dtype=np.uint8).tobytes())
            image.save(self.path_for(target), format="GIF")
            return
        options = {"lossless": True} if image_format == "WEBP" else {}
        Image.fromarray(np.ascontiguousarray(palette[indices])).save(self.path_for(target), format=image_format, **options)

    def write_png(self, target, image: np.ndarray) -> None:
        """Stage an RGB or greyscale uint8 image as PNG."""
        from PIL import Image

        Image.fromarray(image).save(self.path_for(target), format="PNG", compress_level=_PNG_COMPRESSION)

    def __enter__(self) -> "StagedOutputs":
        return self

    def __exit__(self, exc_type, exc, traceback) -> None:
        if exc_type is None:
            for temporary, target in self._pending:
                os.replace(temporary, target)
        else:
            for temporary, _target in self._pending:
                temporary.unlink(missing_ok=True)
        self._pending.clear()


#: zlib level for PNG outputs: 1 is several times faster than Pillow's 6 on big maps, and
#: abstractions (large flat leaves) compress well at any level.
_PNG_COMPRESSION = 1


def _new_file_beside(folder: Path, name: str) -> Path:
    """Create a new empty file ``folder/.NAME.XXXXXXXX.part`` and return its path.

    Like :func:`tempfile.mkstemp` (``O_EXCL``: never an existing file) but with mode
    ``0o666``, which the kernel reduces by the umask exactly as for any file a program
    creates, so outputs get the usual mode with no need to read (or change) the umask.
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
    while True:
        temporary = folder / f".{name}.{secrets.token_hex(4)}.part"
        try:
            os.close(os.open(temporary, flags, 0o666))
        except FileExistsError:
            continue
        return temporary
