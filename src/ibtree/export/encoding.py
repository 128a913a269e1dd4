"""How ibtree's output documents encode values: JSON numbers, masks as runs, leaf boxes.

Shared by the writers of :mod:`ibtree.export` and the chunked solve's document.
"""

from __future__ import annotations

import functools
import gc
import math
from pathlib import Path

import numpy as np
import orjson

from ..core.abstraction import Abstraction
from ..errors import InputError
from ..io.frame import Frame
from ..io.mapdata import first_line
from .validation import brief, json_array

__all__ = [
    "json_number",
    "without_cyclic_gc",
    "leaf_boxes_in_frame",
    "loads_json",
    "mask_from_runs",
    "mask_runs",
    "read_json_document",
    "require_2d",
]


def without_cyclic_gc(function):
    """Run ``function`` with Python's cyclic garbage collector paused (a decorator).

    A document of one small dict or list per leaf allocates millions of containers, and every
    few hundred allocations start a collection that walks the containers made so far: building
    the GeoJSON of a 512 x 512 MovingAI map's 179,000 leaves took 3.4 s so, 0.67 s without (the
    abstraction document 0.44 s and 0.11 s). The documents hold no reference cycles, so the
    collector finds nothing in them; it runs as usual once the function returns (or raises).

    >>> import gc
    >>> without_cyclic_gc(gc.isenabled)(), gc.isenabled()
    (False, True)
    """

    @functools.wraps(function)
    def paused(*args, **kwargs):
        enabled = gc.isenabled()
        gc.disable()
        try:
            return function(*args, **kwargs)
        finally:
            if enabled:
                gc.enable()

    return paused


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

    Raises :class:`~ibtree.errors.InputError` (naming ``known``) when the document is not
    run lengths, or the runs are not counts that fill ``shape`` exactly.

    >>> mask_from_runs({"encoding": "runs", "order": "C", "first": True, "runs": [2, 1, 1]}, (2, 2)).tolist()
    [[True, True], [False, True]]
    """
    shape = tuple(int(s) for s in shape)
    cells = math.prod(shape)
    if document is None:
        return np.ones(shape, dtype=bool)
    if (
        not isinstance(document, dict)
        or document.get("encoding") != "runs"
        or document.get("order", "C") != "C"
        or not isinstance(document.get("first"), bool)
        or not isinstance(document.get("runs"), list)
    ):
        raise InputError(
            f"known: expected run lengths {{'encoding': 'runs', 'first': bool, 'runs': [...]}}, got {brief(document)}"
        )
    runs = json_array(document["runs"], "known.runs", (None,), integer=True, high=cells, most=cells + 1)
    total = int(runs.sum()) if runs.size else 0
    if total != cells:
        raise InputError(f"known: the runs cover {total} cells, the grid has {cells}")
    values = (np.arange(runs.size) % 2 == 0) == document["first"]
    return np.repeat(values, runs).reshape(shape)


@without_cyclic_gc
def loads_json(text):
    """Parse JSON text (bytes or str) from outside: malformed text, nesting deeper than 1024
    levels and integers beyond 64 bits raise :class:`~ibtree.errors.InputError`.

    >>> loads_json(b'{"a": [1, 2.5, null]}')
    {'a': [1, 2.5, None]}
    """
    try:
        return orjson.loads(text)
    except orjson.JSONDecodeError as error:
        raise InputError(f"not a JSON file ({first_line(error)})") from None


def read_json_document(path, formats: tuple[str, ...]) -> dict:
    """The JSON document of a file written by ibtree, checked to have one of ``formats``.

    Raises :class:`~ibtree.errors.InputError` naming ``path`` when the file is missing, is not
    JSON, or has another ``format``.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    try:
        text = path.read_bytes()
    except OSError as error:
        raise InputError(f"{path}: cannot read ({error.strerror})") from None
    try:
        document = loads_json(text)
    except InputError as error:
        raise InputError(f"{path}: {error}") from None
    kind = document.get("format") if isinstance(document, dict) else None
    if not isinstance(kind, str) or kind not in formats:
        raise InputError(f"{path}: format {brief(kind)} is not {' or '.join(repr(f) for f in formats)}")
    return document


def leaf_boxes_in_frame(abstraction: Abstraction, frame: Frame) -> tuple[np.ndarray, np.ndarray]:
    """The leaves' ``(minimum, maximum)`` corners in ``frame``'s metres (checked against the grid)."""
    if len(frame.origin) != abstraction.ndim:
        raise InputError(f"frame: {len(frame.origin)}-D frame for a {abstraction.ndim}-D abstraction")
    if frame.image_rows and tuple(frame.shape or ()) != tuple(abstraction.shape):
        raise InputError(f"frame: made for shape {frame.shape}, the abstraction has {abstraction.shape}")
    lower, upper = abstraction.leaf_boxes()
    return frame.boxes(lower, upper)


def require_2d(abstraction: Abstraction, what: str) -> None:
    """Refuse an abstraction that is not 2-D, naming the output (``what``) that needs 2-D."""
    if abstraction.ndim != 2:
        raise InputError(f"{what} needs a 2-D map; this one has {abstraction.ndim} dimensions")
