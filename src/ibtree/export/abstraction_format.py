"""The ``ibtree.abstraction/1`` format: an abstraction written and read back, losslessly.

=================================  ===========================================  ==========
file                               content                                      lossless
=================================  ===========================================  ==========
``.npz`` (:func:`save`)            every array of the abstraction, a JSON        yes
                                   header with the scalars and the frame
``.json`` (:func:`save`,           :func:`abstraction_document` (leaves,         yes
``solve --json``)                  metrics, p(t), p(y|t), known mask, frame)
=================================  ===========================================  ==========

:func:`load` returns an :class:`~ibtree.Abstraction` equal to the saved one (leaves, interior
nodes, shape, depth, beta, algorithm, every measure, ``p_t``, ``p_y_given_t``,
``p_y_given_t_display``, ``known``, ``frame``, hence the same rendering). JSON numbers are
written in the shortest form that reads back to the same float64, so nothing is rounded.

Unknown is not zero weight: the document keeps the cells the input did not know
(:attr:`~ibtree.Abstraction.known` False) as a mask, cell by cell, whatever their weight.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..core.abstraction import Abstraction
from ..core.variables import VariableSet, variable_set
from ..errors import InputError
from ..io.frame import Frame
from ..io.limits import plain, resolve_max_cells
from ..io.npyfile import NpzArchive
from .encoding import (
    json_number,
    leaf_boxes_in_frame,
    loads_json,
    mask_from_runs,
    mask_runs,
    read_json_document,
    without_cyclic_gc,
)
from .staging import StagedOutputs
from .validation import brief, check_depth, check_leaves, check_shape, json_array, json_float, json_list

__all__ = [
    "ABSTRACTION_FORMAT",
    "abstraction_document",
    "as_json_lists",
    "interior_of_leaves",
    "leaf_table_content",
    "load",
    "save",
    "write_abstraction",
    "write_json_streamed",
]


ABSTRACTION_FORMAT = "ibtree.abstraction/1"


@without_cyclic_gc
def abstraction_document(abstraction: Abstraction, frame: Frame | None = None, *, extra_metrics=None) -> dict:
    """The ``ibtree.abstraction/1`` JSON document of an abstraction.

    Parameters
    ----------
    abstraction : Abstraction
    frame : Frame, optional
        The map frame of the input (e.g. ``MapData.frame``); default the abstraction's own
        :attr:`~ibtree.core.abstraction.Abstraction.frame`. With a frame, the document also
        holds ``"frame"`` (:meth:`~ibtree.io.frame.Frame.to_document`) and ``"leaf_boxes"``.

    Returns
    -------
    dict
        ``{"format", "algorithm", "beta" (None for inf), "shape", "depth", "leaves"
        (sorted rows [level, i0, ...]), "metrics": {I_TX, I_TY, I_XY, H_X, lagrangian,
        n_leaves, n_cells}, "p_t", "p_y_given_t", "p_y_given_t_display", "known"}``,
        measures in bits. ``p_t`` has one number per leaf (same order as ``leaves``);
        ``p_y_given_t`` one row of K numbers per leaf, ``null`` for a leaf without mass;
        ``p_y_given_t_display`` the value writers show for the leaf's known cells
        (:attr:`~ibtree.core.abstraction.Abstraction.p_y_given_t_display`), ``null`` for a leaf
        with no known cell. ``known`` is the cells' known mask as :func:`mask_runs` (``null``:
        every cell known). With a frame, ``"leaf_boxes"`` has one row per leaf (same order):
        ``[xmin, ymin, xmax, ymax]`` in metres for 2-D maps, ``[xmin, ymin, zmin, xmax,
        ymax, zmax]`` for 3-D, cropped to the grid. :func:`ibtree.load` reads the document
        back into an equal abstraction.
        ``extra_metrics`` (a dict of floats in bits, e.g. ``upper_bound`` and ``gap`` of a
        bit-budget solve, :class:`~ibtree.core.budget.BudgetResult`) are added to ``"metrics"``.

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
    *,
    algorithm,
    beta,
    shape,
    depth,
    leaves,
    metrics,
    p_t,
    p_y_given_t,
    p_y_given_t_display,
    known,
    frame: Frame | None = None,
    frame_boxes=None,
) -> dict:
    """The fields of an ``ibtree.abstraction/1`` document from a table of leaves, arrays as
    C-ordered arrays (orjson writes them, NaN as ``null``; :func:`as_json_lists` makes lists).

    The one place the document is laid out: :func:`abstraction_document` fills it from an
    :class:`~ibtree.core.abstraction.Abstraction`, :func:`ibtree.scale.chunked_document` from a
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


#: Rows of an array serialised at a time by :func:`write_json_streamed`.
ROWS_PER_BLOCK = 1 << 16


def write_json_streamed(file, document: dict, *, rows_per_block: int = ROWS_PER_BLOCK) -> None:
    """Write a :func:`leaf_table_content` document to a binary file, its arrays block by block.

    The same JSON as ``StagedOutputs.write_json`` gives (orjson; a NaN in an array as
    ``null``), without the whole text in memory at once: an array of more than
    ``rows_per_block`` rows is serialised that many rows at a time. Memory: the document's
    arrays (which the caller holds) and one block.

    Examples
    --------
    >>> import io, orjson
    >>> file = io.BytesIO()
    >>> write_json_streamed(file, {"a": 1, "rows": np.arange(6).reshape(3, 2)}, rows_per_block=2)
    >>> orjson.loads(file.getvalue())
    {'a': 1, 'rows': [[0, 1], [2, 3], [4, 5]]}
    """
    import orjson

    options = orjson.OPT_SERIALIZE_NUMPY
    file.write(b"{")
    for position, (key, value) in enumerate(document.items()):
        file.write((b"," if position else b"") + orjson.dumps(str(key)) + b":")
        if isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] > rows_per_block:
            file.write(b"[")
            for start in range(0, value.shape[0], rows_per_block):
                block = np.ascontiguousarray(value[start : start + rows_per_block])
                file.write((b"," if start else b"") + orjson.dumps(block, option=options)[1:-1])
            file.write(b"]")
        else:
            file.write(orjson.dumps(value, option=options))
    file.write(b"}\n")


def write_abstraction(
    staged: StagedOutputs, target, abstraction: Abstraction, frame: Frame | None = None, *, extra_metrics=None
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
        algorithm=abstraction.algorithm,
        beta=abstraction.beta,
        shape=abstraction.shape,
        depth=abstraction.depth,
        leaves=abstraction.leaves,
        metrics=abstraction.metrics,
        p_t=abstraction.p_t,
        p_y_given_t=abstraction.p_y_given_t,
        p_y_given_t_display=abstraction.p_y_given_t_display,
        known=mask_runs(abstraction.known),
        frame=frame,
        frame_boxes=None if frame is None else leaf_boxes_in_frame(abstraction, frame),
    )
    for key, value in (extra_metrics or {}).items():
        document["metrics"][key] = float(value)
    if abstraction.variables is not None:
        document["variables"] = variables_entries(abstraction)
    return document


# -- several variables -------------------------------------------------------------------------
def variables_entries(abstraction: Abstraction) -> list[dict]:
    """The ``"variables"`` of a several-variable abstraction's document: per variable its
    ``name``, ``role``, ``weight``, ``columns`` (``[start, stop]`` of ``p_y_given_t``),
    ``I_TV`` and ``I_XV`` in bits.

    >>> import ibtree, numpy as np
    >>> problem = ibtree.Problem.from_variables({"a": np.eye(2)[[0, 1, 1, 1]]}, {"b": np.eye(2)[[0, 0, 1, 1]]})
    >>> [(e["name"], e["role"], e["columns"]) for e in variables_entries(ibtree.q_tree_search(problem, 10))]
    [('a', 'relevant', [0, 2]), ('b', 'private', [2, 4])]
    """
    entries = abstraction.variables.describe()
    for entry, information, total in zip(entries, abstraction.variable_information, abstraction.variable_I_XV):
        entry["I_TV"], entry["I_XV"] = float(information), float(total)
    return entries


def _variables_of(entries, width: int) -> dict:
    """The :class:`Abstraction` fields of a document's ``"variables"`` (none: one variable),
    checked: valid names and weights, columns laid out one after another over ``width``."""
    if entries is None:
        return {}
    roles = {"relevant": {}, "private": {}}
    for entry in entries:
        start, stop = (int(v) for v in entry["columns"])
        roles[entry["role"]][entry["name"]] = stop - start
    spec = variable_set(roles["relevant"], roles["private"], {e["name"]: float(e["weight"]) for e in entries})
    by_name = {e["name"]: e for e in entries}
    if [list(by_name[v.name]["columns"]) for v in spec] != [[v.start, v.stop] for v in spec] or spec.n_columns != width:
        raise InputError(f"variables: columns {[e['columns'] for e in entries]} do not lay out p_y_given_t's {width}")
    return {
        "variables": VariableSet(spec.variables),
        "variable_information": tuple(float(by_name[v.name]["I_TV"]) for v in spec),
        "variable_I_XV": tuple(float(by_name[v.name]["I_XV"]) for v in spec),
    }


#: The scalar measures saved with an abstraction.
_MEASURES = ("I_TX", "I_TY", "I_XY", "H_X", "lagrangian")
#: The searches that write abstractions (:data:`ibtree.ALGORITHMS` and the hard budgets).
ALGORITHM_NAMES = ("qtree", "greedy", "budget")
#: Largest probability a loaded document may hold: 1 and rounding (a sum of p(x) can reach
#: 1 + 2**-52).
PROBABILITY_HIGH = 1.0 + 1e-9
#: Most classes K a loaded document may have.
MAX_CLASSES = 1 << 16


def save(abstraction: Abstraction, path) -> None:
    """Write ``abstraction`` to ``path`` (``.npz`` or ``.json``), all or nothing.

    Parameters
    ----------
    abstraction : Abstraction
        Its :attr:`~ibtree.core.abstraction.Abstraction.frame`, if any, is saved with it.
    path : str or Path
        ``.npz``: compressed numpy arrays; ``.json``: the ``ibtree.abstraction/1`` document.

    Raises
    ------
    InputError
        For another extension, or a folder that does not exist.

    Examples
    --------
    >>> import tempfile, pathlib, ibtree
    >>> tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy([[0.0, 1.0], [0.0, 0.0]]), 10)
    >>> target = pathlib.Path(tempfile.mkdtemp()) / "tree.npz"
    >>> save(tree, target)
    >>> ibtree.load(target).leaves.tolist() == tree.leaves.tolist()
    True
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".npz", ".json"):
        raise InputError(f"{path}: an abstraction is saved as .npz or .json, not {suffix or '(no extension)'!r}")
    with StagedOutputs() as staged:
        if suffix == ".json":
            write_abstraction(staged, path, abstraction)
        else:
            header = _header(abstraction)
            with open(staged.path_for(path), "wb") as handle:
                np.savez_compressed(
                    handle,
                    header=np.array(json.dumps(header)),
                    leaves=abstraction.leaves,
                    interior=abstraction.interior,
                    p_t=abstraction.p_t,
                    p_y_given_t=abstraction.p_y_given_t,
                    p_y_given_t_display=abstraction.p_y_given_t_display,
                    known=abstraction.known,
                )


def _header(abstraction: Abstraction) -> dict:
    return {
        "format": ABSTRACTION_FORMAT,
        "algorithm": abstraction.algorithm,
        "beta": json_number(abstraction.beta),
        "shape": list(abstraction.shape),
        "depth": abstraction.depth,
        "metrics": {name: float(getattr(abstraction, name)) for name in _MEASURES},
        "frame": None if abstraction.frame is None else abstraction.frame.to_document(),
        **({} if abstraction.variables is None else {"variables": variables_entries(abstraction)}),
    }


def load(path, *, max_cells: int | None = None) -> Abstraction:
    """Read a saved abstraction (``.npz`` or ``.json``).

    Parameters
    ----------
    path : str or Path
        A file written by :func:`save` or ``ibtree solve --json`` (``ibtree.abstraction/1``).
        Beta-paths (``ibtree path --json``) are read by :func:`ibtree.load_path`.
    max_cells : int, optional
        Cell budget for the document's grid (default
        :data:`~ibtree.io.limits.DEFAULT_MAX_CELLS`), checked before its masks are built.

    Returns
    -------
    Abstraction
        Equal to the saved one.

    Raises
    ------
    InputError
        Missing, unreadable or malformed file, or another format; a document whose leaves do
        not tile the grid, whose arrays disagree in length or whose numbers are out of range
        (the message names the field).
    """
    path = Path(path)
    budget = resolve_max_cells(max_cells)
    suffix = path.suffix.lower()
    if suffix == ".npz":
        if not path.is_file():
            raise InputError(f"{path}: no such file")
        return _load_npz(path, budget)
    if suffix != ".json":
        raise InputError(f"{path}: ibtree.load reads .npz and .json files, not {suffix or '(no extension)'!r}")
    try:
        document = read_json_document(path, (ABSTRACTION_FORMAT,))
    except InputError as error:
        if "'ibtree.path/1'" in str(error):
            raise InputError(f"{path}: an ibtree.path/1 document; read it with ibtree.load_path") from None
        raise
    try:
        return _abstraction_from_json(document, path, budget)
    except InputError as error:
        raise InputError(f"{path}: {error}") from None
    except (KeyError, TypeError, ValueError, IndexError, OverflowError) as error:  # a check missed
        raise InputError(f"{path}: malformed {ABSTRACTION_FORMAT} document ({type(error).__name__}: {error})") from None


def interior_of_leaves(leaves: np.ndarray, ndim: int) -> np.ndarray:
    """The interior nodes of the pruned tree with these leaves: every proper ancestor.

    Every interior node of an abstraction has a leaf inside the grid below it (an expanded
    node has mass, so a child inside the grid), so the ancestors are exactly the interior
    nodes. Rows ``(level, i_0, ...)`` sorted by level, then lexicographically, as
    :attr:`~ibtree.core.abstraction.Abstraction.interior`.

    >>> interior_of_leaves(np.array([[1, 0], [2, 2], [2, 3]]), 1).tolist()
    [[0, 0], [1, 1]]
    """
    leaves = np.asarray(leaves, dtype=np.int64).reshape(-1, 1 + ndim)
    rows = []
    for level in np.unique(leaves[:, 0]):
        chosen = leaves[leaves[:, 0] == level, 1:]
        for up in range(1, int(level) + 1):
            rows.append(np.column_stack([np.full(chosen.shape[0], level - up), chosen >> up]))
    if not rows:
        return np.empty((0, 1 + ndim), dtype=np.int64)
    return np.unique(np.concatenate(rows), axis=0)


def _table(rows, n_leaves: int, n_classes: int | None, name: str) -> np.ndarray:
    """A ``(n_leaves, K)`` float table from JSON rows, ``None`` rows as NaN."""
    json_list(rows, name, length=n_leaves)
    if n_classes is None:
        n_classes = next((len(r) for r in rows if isinstance(r, list)), 2)
    if not 2 <= n_classes <= MAX_CLASSES:
        raise InputError(f"{name}: rows of {n_classes} values; K is 2 to {MAX_CLASSES}")
    table = np.full((n_leaves, n_classes), np.nan)
    # A leaf without a value is null, or a row of nulls (NaN fills whole rows only).
    filled = [
        j
        for j, row in enumerate(rows)
        if row is not None and not (isinstance(row, list) and all(v is None for v in row))
    ]
    if filled:
        table[filled] = json_array(
            [rows[j] for j in filled], name, (len(filled), n_classes), low=0.0, high=PROBABILITY_HIGH
        )
    return table


def _abstraction_from_json(document: dict, path: Path, budget: int) -> Abstraction:
    for name in ("shape", "depth", "leaves", "beta", "algorithm", "metrics", "p_y_given_t", "p_y_given_t_display"):
        if name not in document:
            raise InputError(f"{name}: missing")
    if "p_t" not in document:
        raise InputError("written by an ibtree without per-leaf p_t and p_y_given_t; it cannot be loaded")
    shape = check_shape(document["shape"], "shape", budget, path)
    depth = check_depth(document["depth"], "depth", shape)
    ndim = len(shape)
    leaves = json_array(document["leaves"], "leaves", (None, 1 + ndim), integer=True, most=math.prod(shape))
    interior = check_leaves(leaves, shape, depth)
    n_leaves = leaves.shape[0]
    p_t = json_array(document["p_t"], "p_t", (n_leaves,), low=0.0, high=PROBABILITY_HIGH)
    p_y_given_t = _table(document["p_y_given_t"], n_leaves, None, "p_y_given_t")
    display = _table(document["p_y_given_t_display"], n_leaves, p_y_given_t.shape[1], "p_y_given_t_display")
    known = mask_from_runs(document.get("known"), shape)
    frame = document.get("frame")
    metrics = document["metrics"]
    if not isinstance(metrics, dict):
        raise InputError(f"metrics: expected a mapping, got {brief(metrics)}")
    for name in _MEASURES:
        if name not in metrics:
            raise InputError(f"metrics.{name}: missing")
    algorithm = document["algorithm"]
    if algorithm not in ALGORITHM_NAMES:
        raise InputError(f"algorithm: expected one of {', '.join(ALGORITHM_NAMES)}, got {brief(algorithm)}")
    return _assemble(
        leaves=leaves,
        interior=interior,
        depth=depth,
        shape=shape,
        beta=json_float(document["beta"], "beta", low=0.0, none=math.inf),
        algorithm=algorithm,
        p_t=p_t,
        p_y_given_t=p_y_given_t,
        display=display,
        known=known,
        metrics={name: json_float(metrics[name], f"metrics.{name}") for name in _MEASURES},
        frame=None if frame is None else Frame.from_document(frame, shape),
        **_variables_of(document.get("variables"), p_y_given_t.shape[1]),
    )


#: The members of a saved ``.npz`` abstraction and the dtype kinds each may have.
_NPZ_MEMBERS = {
    "header": "U",
    "leaves": "iu",
    "interior": "iu",
    "p_t": "f",
    "p_y_given_t": "f",
    "p_y_given_t_display": "f",
    "known": "b",
}
#: Characters of the ``.npz`` header member (a short JSON object).
_HEADER_LIMIT = 1 << 16


def _load_npz(path: Path, budget: int) -> Abstraction:
    with NpzArchive(path) as archive:
        missing = [name for name in _NPZ_MEMBERS if name not in archive]
        if missing:
            raise InputError(f"{path}: not a saved abstraction (no {', '.join(missing)})")
        try:
            text = archive.read("header", max_values=1, kinds="U")
            if text.shape != () or text.dtype.itemsize > 4 * _HEADER_LIMIT:
                raise InputError(f"header: expected one JSON string, got shape {text.shape}")
            header = loads_json(str(text))
            if not isinstance(header, dict) or header.get("format") != ABSTRACTION_FORMAT:
                found = header.get("format") if isinstance(header, dict) else None
                raise InputError(f"format {brief(found)} is not {ABSTRACTION_FORMAT!r}")
            for name in ("shape", "depth", "beta", "algorithm", "metrics"):
                if name not in header:
                    raise InputError(f"header.{name}: missing")
            shape = check_shape(header["shape"], "header.shape", budget, path)
            depth = check_depth(header["depth"], "header.depth", shape)
            cells = math.prod(shape)
            arrays = {}
            for name, kinds in _NPZ_MEMBERS.items():
                if name != "header":
                    arrays[name] = archive.read(
                        name,
                        max_values=cells if name == "known" else max(budget, cells * (1 + len(shape))),
                        kinds=kinds,
                    )
        except InputError as error:
            message = str(error)
            raise InputError(message if message.startswith(str(path)) else f"{path}: {message}") from None
    try:
        leaves = arrays["leaves"].astype(np.int64)
        interior = check_leaves(leaves.reshape(-1, 1 + len(shape)) if leaves.ndim == 2 else leaves, shape, depth)
        stored = arrays["interior"].astype(np.int64)
        if stored.shape != interior.shape or not np.array_equal(stored, interior):
            raise InputError("interior: not the proper ancestors of the leaves")
        n_leaves = leaves.shape[0]
        p_t = _column(arrays["p_t"], "p_t", (n_leaves,))
        p_y_given_t = _column(arrays["p_y_given_t"], "p_y_given_t", (n_leaves, None))
        display = _column(arrays["p_y_given_t_display"], "p_y_given_t_display", p_y_given_t.shape)
        if arrays["known"].shape != shape:
            raise InputError(f"known: shape {arrays['known'].shape}, the grid is {shape}")
        metrics = header["metrics"]
        if not isinstance(metrics, dict) or any(name not in metrics for name in _MEASURES):
            raise InputError(f"header.metrics: expected {', '.join(_MEASURES)}, got {brief(metrics)}")
        algorithm = header["algorithm"]
        if algorithm not in ALGORITHM_NAMES:
            raise InputError(f"header.algorithm: expected one of {', '.join(ALGORITHM_NAMES)}, got {brief(algorithm)}")
        frame = header.get("frame")
        return _assemble(
            leaves=leaves,
            interior=interior,
            depth=depth,
            shape=shape,
            beta=json_float(header["beta"], "header.beta", low=0.0, none=math.inf),
            algorithm=algorithm,
            p_t=p_t,
            p_y_given_t=p_y_given_t,
            display=display,
            known=arrays["known"].astype(bool),
            metrics={name: json_float(metrics[name], f"header.metrics.{name}") for name in _MEASURES},
            frame=None if frame is None else Frame.from_document(frame, shape),
            **_variables_of(header.get("variables"), arrays["p_y_given_t"].shape[1]),
        )
    except InputError as error:
        raise InputError(f"{path}: {error}") from None


def _column(array: np.ndarray, name: str, shape) -> np.ndarray:
    """A float member of the expected shape (None: any length >= 2 on that axis), values in
    [0, 1] or NaN (whole rows of NaN in the tables)."""
    if array.ndim != len(shape) or any(want is not None and got != want for got, want in zip(array.shape, shape)):
        raise InputError(f"{name}: shape {array.shape}, expected {tuple('K' if s is None else s for s in shape)}")
    if len(shape) == 2 and not 2 <= array.shape[1] <= MAX_CLASSES:
        raise InputError(f"{name}: {array.shape[1]} classes; K is 2 to {MAX_CLASSES}")
    values = array.astype(np.float64)
    with np.errstate(invalid="ignore"):
        bad = ~((values >= 0.0) & (values <= PROBABILITY_HIGH)) & ~np.isnan(values)
    if name == "p_t":
        bad |= np.isnan(values)
    if bad.any():
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InputError(f"{name}: {plain(values[where])} at index {where}, outside [0, 1]")
    return values


def _assemble(
    *, leaves, interior, depth, shape, beta, algorithm, p_t, p_y_given_t, display, known, metrics, frame, **several
):
    if known.shape != shape:
        raise InputError(f"known: shape {known.shape}, the grid is {shape}")
    for array in (leaves, interior, p_t, p_y_given_t, display, known):
        array.flags.writeable = False
    return Abstraction(
        leaves=leaves,
        interior=interior,
        depth=depth,
        shape=shape,
        beta=beta,
        algorithm=algorithm,
        p_t=p_t,
        p_y_given_t=p_y_given_t,
        **metrics,
        known=known,
        p_y_given_t_display=display,
        frame=frame,
        # Only the hard budgets' tree knapsack (or HiGHS) writes this algorithm.
        hard_budget=algorithm == "budget",
        **several,  # the variables of a several-variable tree (_variables_of)
    )
