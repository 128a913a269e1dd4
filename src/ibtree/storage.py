"""Saving and loading results: abstractions (``.npz``, ``.json``) and beta-paths (``.json``).

=================================  ===========================================  ==========
file                               content                                      lossless
=================================  ===========================================  ==========
``.npz`` (:func:`save`)            every array of the abstraction, a JSON        yes
                                   header with the scalars and the frame
``.json`` ``ibtree.abstraction/1``  :func:`~ibtree.export.abstraction_document`   yes
(:func:`save`, ``solve --json``)   (leaves, metrics, p(t), p(y|t), known mask,
                                   frame)
``.json`` ``ibtree.path/1``        :func:`~ibtree.export.path_document` (every   yes
(``ibtree path --json``)           node's beta*, breakpoints, the problem)
=================================  ===========================================  ==========

:func:`load` returns an :class:`~ibtree.abstraction.Abstraction` equal to the saved one
(leaves, interior nodes, shape, depth, beta, algorithm, every measure, ``p_t``,
``p_y_given_t``, ``p_y_given_t_display``, ``known``, ``frame``, hence the same rendering),
or a :class:`~ibtree.path.BetaPath` whose ``at(beta)`` gives the tree of any beta. JSON
numbers are written in the shortest form that reads back to the same float64, so nothing
is rounded. ``ibtree.path/1`` documents written before the ``problem`` member was added
cannot give trees and are refused with a message saying so.
"""

from __future__ import annotations

import json
import math
import zipfile
from pathlib import Path

import numpy as np

from .abstraction import Abstraction
from .errors import InputError
from .export import (
    ABSTRACTION_FORMAT,
    PATH_FORMAT,
    StagedOutputs,
    json_number,
    mask_from_runs,
    write_abstraction,
)
from .frame import Frame
from .levels import compute_levels
from .path import BetaPath, Breakpoints
from .problem import Problem

__all__ = ["save", "load", "interior_of_leaves"]

#: The scalar measures saved with an abstraction.
_MEASURES = ("I_TX", "I_TY", "I_XY", "H_X", "lagrangian")


def save(abstraction: Abstraction, path) -> None:
    """Write ``abstraction`` to ``path`` (``.npz`` or ``.json``), all or nothing.

    Parameters
    ----------
    abstraction : Abstraction
        Its :attr:`~ibtree.abstraction.Abstraction.frame`, if any, is saved with it.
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
    >>> tree.save(target)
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
    }


def load(path) -> Abstraction | BetaPath:
    """Read a saved abstraction (``.npz``, ``.json``) or beta-path (``.json``).

    Parameters
    ----------
    path : str or Path
        A file written by :meth:`Abstraction.save <ibtree.abstraction.Abstraction.save>`,
        ``ibtree solve --json`` (``ibtree.abstraction/1``) or ``ibtree path --json``
        (``ibtree.path/1``).

    Returns
    -------
    Abstraction or BetaPath
        By the file's ``format``: an abstraction equal to the saved one, or a beta-path
        (its levels recomputed from the saved problem) whose ``at(beta)``,
        ``with_max_leaves`` and ``with_max_bits`` work as on the original.

    Raises
    ------
    InputError
        Missing, unreadable or malformed file, or an unknown format.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix == ".npz":
        return _load_npz(path)
    if suffix != ".json":
        raise InputError(f"{path}: ibtree.load reads .npz and .json files, not {suffix or '(no extension)'!r}")
    try:
        document = json.loads(path.read_bytes())
    except (ValueError, UnicodeDecodeError) as error:
        raise InputError(f"{path}: not a JSON file ({str(error).splitlines()[0]})") from None
    kind = document.get("format") if isinstance(document, dict) else None
    try:
        if kind == ABSTRACTION_FORMAT:
            return _abstraction_from_json(document)
        if kind == PATH_FORMAT:
            return _path_from_json(document, path)
    except InputError as error:
        raise InputError(f"{path}: {error}") from None
    except (KeyError, TypeError, ValueError, IndexError) as error:
        raise InputError(f"{path}: malformed {kind} document ({type(error).__name__}: {error})") from None
    raise InputError(f"{path}: format {kind!r} is neither {ABSTRACTION_FORMAT!r} nor {PATH_FORMAT!r}")


def interior_of_leaves(leaves: np.ndarray, ndim: int) -> np.ndarray:
    """The interior nodes of the pruned tree with these leaves: every proper ancestor.

    Every interior node of an abstraction has a leaf inside the grid below it (an expanded
    node has mass, so a child inside the grid), so the ancestors are exactly the interior
    nodes. Rows ``(level, i_0, ...)`` sorted by level, then lexicographically, as
    :attr:`~ibtree.abstraction.Abstraction.interior`.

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
    if len(rows) != n_leaves:
        raise InputError(f"{name}: {len(rows)} rows for {n_leaves} leaves")
    width = n_classes if n_classes is not None else next((len(r) for r in rows if r is not None), 0)
    table = np.full((n_leaves, width), np.nan)
    for j, row in enumerate(rows):
        if row is not None:
            if len(row) != width:
                raise InputError(f"{name}: row {j} has {len(row)} values, expected {width}")
            table[j] = [math.nan if v is None else float(v) for v in row]
    return table


def _abstraction_from_json(document: dict) -> Abstraction:
    shape = tuple(int(s) for s in document["shape"])
    ndim = len(shape)
    leaves = np.asarray(document["leaves"], dtype=np.int64).reshape(-1, 1 + ndim)
    if "p_t" not in document:
        raise InputError("written by an ibtree without per-leaf p_t and p_y_given_t; it cannot be loaded")
    n_leaves = leaves.shape[0]
    p_t = np.asarray(document["p_t"], dtype=np.float64).reshape(n_leaves)
    p_y_given_t = _table(document["p_y_given_t"], n_leaves, None, "p_y_given_t")
    display = _table(document["p_y_given_t_display"], n_leaves, p_y_given_t.shape[1], "p_y_given_t_display")
    known = mask_from_runs(document.get("known"), shape)
    frame = document.get("frame")
    metrics = document["metrics"]
    return _assemble(
        leaves=leaves,
        interior=interior_of_leaves(leaves, ndim),
        depth=int(document["depth"]),
        shape=shape,
        beta=math.inf if document["beta"] is None else float(document["beta"]),
        algorithm=str(document["algorithm"]),
        p_t=p_t,
        p_y_given_t=p_y_given_t,
        display=display,
        known=known,
        metrics={name: float(metrics[name]) for name in _MEASURES},
        frame=None if frame is None else Frame.from_document(frame, shape),
    )


def _load_npz(path: Path) -> Abstraction:
    try:
        with np.load(path, allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as error:
        raise InputError(f"{path}: cannot read .npz archive ({str(error).splitlines()[0]})") from None
    needed = ("header", "leaves", "interior", "p_t", "p_y_given_t", "p_y_given_t_display", "known")
    missing = [name for name in needed if name not in arrays]
    if missing:
        raise InputError(f"{path}: not a saved abstraction (no {', '.join(missing)})")
    try:
        header = json.loads(str(arrays["header"]))
        if header.get("format") != ABSTRACTION_FORMAT:
            raise InputError(f"format {header.get('format')!r} is not {ABSTRACTION_FORMAT!r}")
        shape = tuple(int(s) for s in header["shape"])
        frame = header.get("frame")
        return _assemble(
            leaves=arrays["leaves"].astype(np.int64),
            interior=arrays["interior"].astype(np.int64),
            depth=int(header["depth"]),
            shape=shape,
            beta=math.inf if header["beta"] is None else float(header["beta"]),
            algorithm=str(header["algorithm"]),
            p_t=arrays["p_t"].astype(np.float64),
            p_y_given_t=arrays["p_y_given_t"].astype(np.float64),
            display=arrays["p_y_given_t_display"].astype(np.float64),
            known=arrays["known"].astype(bool),
            metrics={name: float(header["metrics"][name]) for name in _MEASURES},
            frame=None if frame is None else Frame.from_document(frame, shape),
        )
    except InputError as error:
        raise InputError(f"{path}: {error}") from None
    except (KeyError, TypeError, ValueError) as error:
        raise InputError(f"{path}: malformed saved abstraction ({type(error).__name__}: {error})") from None


def _assemble(*, leaves, interior, depth, shape, beta, algorithm, p_t, p_y_given_t, display, known, metrics, frame):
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
    )


def _path_from_json(document: dict, path: Path) -> BetaPath:
    shape = tuple(int(s) for s in document["shape"])
    problem_document = document.get("problem")
    if problem_document is None:
        raise InputError(
            "this ibtree.path/1 document has no 'problem' member (written by an older ibtree), "
            "so no tree can be rebuilt from it; rerun 'ibtree path'"
        )
    n_classes = int(problem_document["n_classes"])
    conditional = np.asarray(problem_document["conditional"], dtype=np.float64).reshape((n_classes,) + shape)
    weight = np.asarray(problem_document["weight"], dtype=np.float64).reshape(shape)
    known = mask_from_runs(problem_document.get("known"), shape)
    problem = Problem.from_conditional(np.moveaxis(conditional, 0, -1), prior=weight, known=known)
    if problem.depth != int(document["depth"]):
        raise InputError(f"depth {document['depth']} does not fit the shape {shape}")
    levels = compute_levels(problem)
    ndim = len(shape)
    beta_star = [np.full(level.shape, math.inf) for level in levels.a]
    for row in document["nodes"]:
        level, index, value = int(row[0]), tuple(int(i) for i in row[1 : 1 + ndim]), row[1 + ndim]
        beta_star[level][index] = math.inf if value is None else float(value)
    for array in beta_star:
        array.flags.writeable = False
    rows = document["breakpoints"]
    columns = [
        np.array([float(r[0]) for r in rows]),
        np.array([int(r[1]) for r in rows], dtype=np.int64),
        np.array([float(r[2]) for r in rows]),
        np.array([float(r[3]) for r in rows]),
    ]
    for array in columns:
        array.flags.writeable = False
    return BetaPath(
        levels=levels,
        algorithm=str(document["algorithm"]),
        beta_star=tuple(beta_star),
        breakpoints=Breakpoints(*columns),
    )
