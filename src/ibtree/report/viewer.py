"""The interactive viewer: one self-contained HTML page with every tree of a map.

:func:`viewer_html` turns the exact beta-path (:func:`~ibtree.core.path.beta_path`) of a 2-D
occupancy map into one HTML file that works offline: the front-end code (JavaScript, CSS,
an HTML template, all package data in ``ibtree/report/data/viewer/``) and the data are inlined, so
the page makes no request of any kind. The page draws the tree for any beta on a canvas, with
a slider that stops at every breakpoint, the readouts, the information plane and the
cardinality curve, and a readout of the leaf under the pointer.

The data travel as typed arrays (deflate-compressed, base64 in ``<script>`` elements), level
by level in C order of each level's nodes, only the nodes that meet the grid (level ``k`` has
``ceil(s_i / 2**(depth - k))`` nodes on axis ``i``):

* ``rank_<algorithm>`` (levels ``0 .. depth - 1``): the position of each node's ``beta*``
  among the breakpoints, ``searchsorted(breakpoints.beta, beta*)`` (``m``: never expanded).
  The tree just below breakpoint ``j`` (on ``(beta[j-1], beta[j]]``) has exactly the nodes
  of rank ``< j`` as interior nodes, so a redraw is integer comparisons, exact in beta;
* ``step`` (levels ``0 .. depth``): the colour of each node, ``p(occupied | t)`` in the 253
  steps of :meth:`~ibtree.core.abstraction.Abstraction.render_image`, from the display value of
  :attr:`~ibtree.core.abstraction.Abstraction.p_y_given_t_display` (255: no known cell);
* ``p_occupied`` and ``log2_p_t`` (float32): the hover readout of every node;
* ``known`` (cells, only when some cell is unknown): drawn in the unknown colour;
* the breakpoint table of each algorithm (float64, int32): the readouts and the curves.

Arrays may be byte-shuffled before compression (see :func:`_encode`).
"""

from __future__ import annotations

import base64
import html
import json
import re
import zlib
from collections.abc import Sequence
from importlib import resources

import numpy as np

from ..core.levels import Levels, compute_levels, level_shape, sum_children
from ..core.path import beta_path
from ..core.problem import Problem
from ..core.search import ALGORITHMS
from ..errors import InputError
from ..export.image import UNKNOWN_RGB
from ..io.frame import Frame

__all__ = ["VIEWER_FORMAT", "script_json", "viewer_data", "viewer_html", "write_viewer"]

#: Version tag of the data block the page reads.
VIEWER_FORMAT = "ibtree.viewer/1"
#: Colour steps of p(occupied | t), as in the PNG renderings (white to red in 253 steps).
_STEPS = 252
#: Colour slots beyond the steps: a node with no known cell (all its cells are painted
#: unknown) and unknown cells (the renderings' :data:`~ibtree.export.image.UNKNOWN_RGB`).
_NO_MASS, _UNKNOWN = 255, 254
_NO_MASS_RGB = tuple(int(v) for v in UNKNOWN_RGB[0])
_UNKNOWN_RGB = tuple(int(v) for v in UNKNOWN_RGB[0])
#: zlib level: level 6 costs about twice level 1 and gains little on these arrays.
_COMPRESSION = 1


def _crop(array: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """The leading ``shape`` block of the last ``len(shape)`` axes (no copy)."""
    lead = (slice(None),) * (array.ndim - len(shape))
    return array[lead + tuple(slice(0, s) for s in shape)]


def _palette() -> list[list[int]]:
    """RGB of the 256 colour slots: steps ``0 .. 252`` of p(occupied), then no-mass and unknown.

    The same arithmetic as the PNG renderings (``[1 - o, o] @ [white, red]``, rounded), so the
    page and :meth:`~ibtree.core.abstraction.Abstraction.render_image` agree pixel for pixel.
    """
    occupied = np.arange(_STEPS + 1) / _STEPS
    weights = np.column_stack([1.0 - occupied, occupied])
    mix = np.clip(np.rint(weights @ np.array([(255.0, 255.0, 255.0), (200.0, 0.0, 0.0)])), 0, 255)
    palette = mix.astype(int).tolist() + [[0, 0, 0]] * (256 - _STEPS - 1)
    palette[_NO_MASS] = list(_NO_MASS_RGB)
    palette[_UNKNOWN] = list(_UNKNOWN_RGB)
    return palette


def _rank_dtype(n_breakpoints: int):
    """The smallest unsigned type holding ranks ``0 .. n_breakpoints``."""
    for dtype in (np.uint8, np.uint16, np.uint32):
        if n_breakpoints <= np.iinfo(dtype).max:
            return dtype
    raise InputError(f"view: {n_breakpoints} breakpoints do not fit the page's 32-bit ranks")


def _ranks(path, level_shapes: list[tuple[int, ...]]) -> np.ndarray:
    """Rank of every interior-level node's ``beta*`` among the breakpoints, levels concatenated."""
    nodes, beta_star = path.node_table()
    table = path.breakpoints.beta
    parts = []
    for level, shape in enumerate(level_shapes[:-1]):
        rows = nodes[:, 0] == level
        index = nodes[rows, 1:]
        inside = (index < np.asarray(shape)).all(axis=1)
        rank = np.full(shape, len(table), dtype=np.int64)
        rank[tuple(index[inside].T)] = np.searchsorted(table, beta_star[rows][inside], side="left")
        parts.append(rank.reshape(-1))
    ranks = np.concatenate(parts) if parts else np.empty(0, np.int64)
    return ranks.astype(_rank_dtype(len(table)))


def viewer_data(
    problem: Problem | Levels,
    *,
    algorithms: Sequence[str] = tuple(ALGORITHMS),
    frame: Frame | None = None,
    known: np.ndarray | None = None,
    title: str = "",
    source: str = "",
) -> tuple[dict, dict[str, np.ndarray]]:
    """The page's data: a JSON-ready description and the typed arrays it names.

    Parameters
    ----------
    problem : Problem or Levels
        A 2-D map with K = 2 (occupancy).
    algorithms : sequence of {"qtree", "greedy"}
        The beta-paths to include; the page toggles between them.
    frame : Frame, optional
        The map frame: hovered boxes are also given in metres.
    known : ndarray of bool, shape grid, optional
        Known cells (default ``problem.known``); the others are drawn as
        unknown.
    title, source : str, optional
        Shown on the page.

    Returns
    -------
    meta : dict
        Shapes, measures, frame, palette and, for each array, its name, dtype and length.
    arrays : dict of str to ndarray
        The arrays (C order, one dimension), in the order of ``meta["arrays"]``.

    Examples
    --------
    >>> meta, arrays = viewer_data(Problem.from_occupancy([[0.0, 1.0], [0.0, 0.0]]))
    >>> meta["level_shapes"], arrays["rank_qtree"].tolist(), arrays["step"].tolist()
    ([[1, 1], [2, 2]], [0], [63, 0, 252, 0, 0])
    >>> meta["algorithms"]["qtree"]["n_breakpoints"], arrays["bp_n_leaves_qtree"].tolist()
    (1, [4])
    """
    levels = problem if isinstance(problem, Levels) else compute_levels(problem)
    problem = levels.problem
    if problem.ndim != 2 or (problem.variables is None and problem.n_classes != 2):
        raise InputError(f"view: needs a 2-D occupancy map (K = 2), got {problem.ndim}-D with K = {problem.n_classes}")
    layers = _layers(problem)
    for name in algorithms:
        if name not in ALGORITHMS:
            raise InputError(f"view: algorithm {name!r} is not one of {', '.join(ALGORITHMS)}")
    depth = problem.depth
    level_shapes = [level_shape(problem.shape, depth, level) for level in range(depth + 1)]
    sizes = [int(np.prod(shape)) for shape in level_shapes]
    total = sum(sizes)
    # Filled level by level in place: no list of parts and no second copy at concatenation.
    # One layer (colour and readout of every node) per shown class: p(occupied | t) for one
    # variable ("step", "p_occupied"); for several, "step_<n>" and "p_<n>" of layer n.
    names = (
        [("step", "p_occupied")] if problem.variables is None else [(f"step_{n}", f"p_{n}") for n in range(len(layers))]
    )
    arrays: dict[str, np.ndarray] = {}
    for step_name, p_name in names:
        arrays[step_name] = np.empty(total, dtype=np.uint8)
        arrays[p_name] = np.empty(total, dtype=np.float32)
    arrays["log2_p_t"] = np.empty(total, dtype=np.float32)
    known = problem.known if known is None else np.asarray(known, dtype=bool)
    if known.shape != problem.shape:
        raise InputError(f"view: known mask of shape {known.shape} for a map of shape {problem.shape}")
    # p(t) from the first variable's classes (every variable's sum to it).
    first = slice(0, 2) if problem.variables is None else problem.variables[0].columns
    for (step_name, p_name), layer in zip(names, layers):
        column = layer["column"]
        # A node without mass is coloured as Abstraction.p_y_given_t_display does: the plain
        # mean of p(v | x) over its known cells (per level: known cells and their sum).
        known_cells = [known.astype(np.float64)]
        known_occupied = [np.where(known, problem.conditional[column], 0.0)]
        for _level in range(depth):
            known_cells.insert(0, sum_children(known_cells[0], 2))
            known_occupied.insert(0, sum_children(known_occupied[0], 2))
        start = 0
        for level, (shape, size) in enumerate(zip(level_shapes, sizes)):
            here = slice(start, start + size)
            start += size
            mass = _crop(levels.mass[level], shape)
            p_t = mass[first].sum(axis=0).reshape(-1)
            has_mass = p_t > 0
            occupied = np.full(p_t.shape, np.nan)
            np.divide(mass[column].reshape(-1), p_t, out=occupied, where=has_mass)
            arrays[p_name][here] = occupied
            step = arrays[step_name][here]
            step.fill(_NO_MASS)
            step[has_mass] = np.rint(np.clip(occupied[has_mass], 0.0, 1.0) * _STEPS)
            count = known_cells[level].reshape(-1)
            shown = ~has_mass & (count > 0)
            step[shown] = np.rint(known_occupied[level].reshape(-1)[shown] / count[shown] * _STEPS)
            del occupied, count, shown
            if step_name == names[0][0]:
                log_mass = np.full(p_t.shape, -np.inf)
                np.log2(p_t, out=log_mass, where=has_mass)
                arrays["log2_p_t"][here] = log_mass
                del log_mass
            del p_t
        del known_cells, known_occupied
    if not known.all():
        arrays["known"] = known.reshape(-1).astype(np.uint8)
    paths = {}
    for name in dict.fromkeys(algorithms):
        path = beta_path(levels, algorithm=name)
        table = path.breakpoints
        arrays[f"rank_{name}"] = _ranks(path, level_shapes)
        arrays[f"bp_beta_{name}"] = np.asarray(table.beta, dtype=np.float64)
        arrays[f"bp_n_leaves_{name}"] = np.asarray(table.n_leaves, dtype=np.int32)
        arrays[f"bp_I_TX_{name}"] = np.asarray(table.I_TX, dtype=np.float64)
        arrays[f"bp_I_TY_{name}"] = np.asarray(table.I_TY, dtype=np.float64)
        if problem.variables is not None:  # each variable's I(T;V) at every breakpoint
            plane = path.information_plane()
            for index, variable in enumerate(problem.variables):
                arrays[f"bp_I_TV_{name}_{index}"] = np.asarray(plane[variable.name], dtype=np.float64)
        paths[name] = {"n_breakpoints": len(table)}
    meta = {
        "format": VIEWER_FORMAT,
        "title": title,
        "source": source,
        "shape": list(problem.shape),
        "depth": depth,
        "level_shapes": [list(shape) for shape in level_shapes],
        "I_XY": levels.mutual_information,
        "H_X": levels.entropy,
        "n_cells": problem.n_cells,
        "algorithms": paths,
        "frame": None if frame is None else _frame_document(frame),
        "palette": _palette(),
        "colour_slots": {"no_mass": _NO_MASS, "unknown": _UNKNOWN},
        "layers": [{"label": layer["label"], "variable": layer["variable"]} for layer in layers],
        "variables": None
        if problem.variables is None
        else [
            {"name": v.name, "role": v.role, "weight": v.weight, "I_XV": bits}
            for v, bits in zip(problem.variables, levels.information_by_variable)
        ],
        "arrays": [
            {"name": key, "dtype": value.dtype.name, "length": int(value.size)} for key, value in arrays.items()
        ],
    }
    return meta, arrays


def _layers(problem: Problem) -> list[dict]:
    """The colour layers of the page: ``p(occupied | t)`` for one variable; for several, each
    variable's ``p(v = 1 | t)`` (K = 2) or each of its classes' ``p(v = y | t)`` (K >= 3).
    ``column``: the class's row among the masses; ``variable``: the variable's position."""
    if problem.variables is None:
        return [{"label": "p(occupied | t)", "variable": 0, "column": 1}]
    layers = []
    for index, variable in enumerate(problem.variables):
        classes = (1,) if variable.n_classes == 2 else range(variable.n_classes)
        for y in classes:
            label = f"p({variable.name} = {y} | t)"
            layers.append({"label": label, "variable": index, "column": variable.start + y})
    return layers


def _frame_document(frame: Frame) -> dict:
    """:meth:`Frame.boxes` of a 2-D grid as an affine map, for the page's hover readout.

    ``[x_min, y_min, x_max, y_max] = matrix @ [r0, c0, r1, c1] + offset`` for the cell box
    ``[r0, r1) x [c0, c1)``. The map is affine, so it is read off :meth:`Frame.boxes` itself
    (at the zero box and the four unit vectors): the page cannot drift from it.
    """
    if len(frame.origin) != 2:
        raise InputError(f"view: a {len(frame.origin)}-D frame for a 2-D map")

    def corners(vector):
        low, high = frame.boxes([vector[:2]], [vector[2:]])
        return np.concatenate([low[0], high[0]])

    offset = corners(np.zeros(4))
    matrix = np.column_stack([corners(np.eye(4)[i]) - offset for i in range(4)])
    return {"matrix": matrix.tolist(), "offset": offset.tolist(), "document": frame.to_document()}


def _encode(array: np.ndarray) -> tuple[str, bool]:
    """Deflate (zlib) and base64 a one-dimensional array's little-endian bytes.

    The bytes are also tried byte-shuffled (byte ``b`` of every element, then byte ``b + 1``,
    ...; as blosc and HDF5 do), which puts the slowly varying high bytes of sorted or smooth
    values together: some 25 % smaller on maps with a million breakpoints, larger on maps
    of a few repeated values. The smaller wins. Returns the text and whether it is shuffled.
    """
    array = np.ascontiguousarray(array, dtype=array.dtype.newbyteorder("<"))
    plain = zlib.compress(array.tobytes(), _COMPRESSION)
    shuffled = None
    if array.itemsize > 1:
        shuffled = zlib.compress(array.view(np.uint8).reshape(-1, array.itemsize).T.tobytes(), _COMPRESSION)
    use_shuffled = shuffled is not None and len(shuffled) < len(plain)
    return base64.b64encode(shuffled if use_shuffled else plain).decode("ascii"), use_shuffled


def _asset(name: str) -> str:
    return resources.files("ibtree.report").joinpath("data", "viewer", name).read_text(encoding="utf-8")


def viewer_html(problem: Problem | Levels, **options) -> str:
    """The viewer page of a map: one self-contained HTML document (no external reference).

    Parameters
    ----------
    problem : Problem or Levels
        A 2-D occupancy map.
    **options
        ``algorithms``, ``frame``, ``known``, ``title``, ``source`` as for :func:`viewer_data`.

    Returns
    -------
    str
        The page. It exposes ``window.ibtree`` with ``setBeta(beta)``, ``setAlgorithm(name)``
        and ``state()`` (``{beta, n_leaves, I_TY, I_TX, lagrangian, algorithm}`` of the tree
        on screen, bits) once ``window.ibtree.ready`` is true.

    Examples
    --------
    >>> page = viewer_html(Problem.from_occupancy([[0.0, 1.0], [0.0, 0.0]]), title="tiny")
    >>> page.startswith("<!DOCTYPE html>"), "://" in page
    (True, False)
    """
    meta, arrays = viewer_data(problem, **options)
    blocks = []
    for spec in meta["arrays"]:
        text, spec["shuffled"] = _encode(arrays[spec["name"]])
        blocks.append(f'<script type="application/octet-stream" id="ibtree-array-{spec["name"]}">{text}</script>')
    blocks = "\n".join(blocks)
    meta_text = script_json(meta)
    replacements = {
        "TITLE": html.escape(meta["title"] or "ibtree viewer"),
        "CSS": _asset("viewer.css"),
        "META": meta_text,
        "ARRAYS": blocks,
        "SCRIPT": _asset("viewer.js"),
    }
    # One pass over the template: a title holding "{{SCRIPT}}" stays text.
    return _FIELD.sub(lambda match: replacements[match.group(1)], _asset("viewer.html"))


_FIELD = re.compile(r"\{\{(TITLE|CSS|META|ARRAYS|SCRIPT)\}\}")


def script_json(value) -> str:
    """JSON safe inside a ``<script>`` element: ``<``, ``>`` and ``&`` (which JSON holds only
    in strings) as ``\\u`` escapes, so no ``</script>``, ``<!--`` or ``</textarea>`` in a map
    name can end the element or change how the page is parsed.

    >>> script_json({"title": "</script><!--"})
    '{"title": "\\\\u003c/script\\\\u003e\\\\u003c!--"}'
    """
    text = json.dumps(value, allow_nan=False, default=_json_default)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _json_default(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    raise TypeError(f"cannot serialise {type(value).__name__}")


def write_viewer(staged, target, problem: Problem | Levels, **options):
    """Stage the :func:`viewer_html` page of ``problem`` at ``target`` (a ``StagedOutputs``).

    Returns
    -------
    pathlib.Path
        The staged target.
    """
    document = viewer_html(problem, **options)
    staged.path_for(target).write_text(document, encoding="utf-8")
    from pathlib import Path

    return Path(target)
