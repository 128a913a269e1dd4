"""GeoJSON out: one Polygon per leaf of a 2-D abstraction, in map-frame metres."""

from __future__ import annotations

import math

import numpy as np

from ..core.abstraction import Abstraction
from ..io.frame import Frame, cell_frame
from .abstraction_format import ABSTRACTION_FORMAT
from .encoding import leaf_boxes_in_frame, require_2d, without_cyclic_gc

__all__ = ["geojson_document", "geojson_member", "leaf_features"]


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
        :attr:`~ibtree.core.abstraction.Abstraction.p_y_given_t_display`, ``p(y=1|t)`` where
        ``p(t) > 0``; None when no cell of the leaf is known), ``p_t``, ``known_fraction``
        (the share of the leaf's cells that are known, 0 to 1) and ``unknown`` (True exactly
        when no cell of the leaf is known). K > 2 maps give ``p_y`` (the list) instead of
        ``p_occupied``; a several-variable tree gives ``p_<name>`` per variable instead (its
        ``p(v=1|t)`` for K = 2, the list for more classes). A polygon cannot say which of its
        cells are unknown: a leaf with ``0 < known_fraction < 1`` mixes both (the ROS map and
        the JSON mask are per cell).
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
    require_2d(abstraction, "GeoJSON")
    units = "m"
    if frame is None:
        frame = abstraction.frame
    if frame is None:
        frame = cell_frame(abstraction.shape)
        units = "cells"
    minimum, maximum = leaf_boxes_in_frame(abstraction, frame)
    features = leaf_features(
        abstraction.leaves[:, 0],
        minimum,
        maximum,
        abstraction.p_t,
        abstraction.p_y_given_t_display,
        abstraction.leaf_known_cells,
        abstraction.leaf_cells,
        several=_per_variable(abstraction),
    )
    return {
        "type": "FeatureCollection",
        "features": features,
        "ibtree": geojson_member(frame, units),
    }


def geojson_member(frame: Frame, units: str) -> dict:
    """The foreign member ``"ibtree"`` of a FeatureCollection: format, units and frame."""
    return {"format": ABSTRACTION_FORMAT, "units": units, "frame": frame.to_document()}


@without_cyclic_gc
def leaf_features(levels, minimum, maximum, p_t, p_y_given_t_display, known_cells, leaf_cells, *, several=None) -> list:
    """The GeoJSON Features of a table of leaves (see :func:`geojson_document`).

    Parameters
    ----------
    levels : array_like of int, shape (n,)
    minimum, maximum : ndarray of float64, shape (n, 2)
        The leaves' corners in the frame.
    p_t : array_like of float, shape (n,)
    p_y_given_t_display : ndarray of float64, shape (n, K)
    known_cells, leaf_cells : array_like of int, shape (n,)
        Known cells of every leaf, and its cells inside the grid.
    several : dict, optional
        Several variables: property name to per-leaf values (replacing ``p_occupied``).

    Returns
    -------
    list of dict
    """
    x0, y0 = minimum[:, 0].tolist(), minimum[:, 1].tolist()
    x1, y1 = maximum[:, 0].tolist(), maximum[:, 1].tolist()
    levels = np.asarray(levels).tolist()
    p_t = np.asarray(p_t).tolist()
    conditional = np.asarray(p_y_given_t_display)
    binary = conditional.shape[1] == 2
    known_cells = np.asarray(known_cells)
    fraction = (known_cells / np.asarray(leaf_cells)).tolist()
    unknown = (known_cells == 0).tolist()
    if binary:
        occupied = [None if math.isnan(v) else v for v in conditional[:, 1].tolist()]
    else:
        rows = conditional.tolist()
        classes = [None if math.isnan(row[0]) else row for row in rows]
    features = []
    for j in range(len(levels)):
        properties = {"level": levels[j]}
        if several:
            properties.update((key, values[j]) for key, values in several.items())
        elif binary:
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
    return features


def _per_variable(abstraction: Abstraction) -> dict[str, list]:
    """Several variables: property ``p_<name>`` per variable, the display ``p(v=1|t)`` of a
    K = 2 variable or the list ``p(v|t)`` of a K-class one (``None`` for a leaf with no
    known cell); ``{}`` for one variable."""
    if abstraction.variables is None:
        return {}
    out = {}
    for variable in abstraction.variables:
        values = abstraction.p_v_given_t(variable.name, display=True)
        if variable.n_classes == 2:
            out[f"p_{variable.name}"] = [None if math.isnan(v) else v for v in values[:, 1].tolist()]
        else:
            out[f"p_{variable.name}"] = [None if math.isnan(row[0]) else row for row in values.tolist()]
    return out
