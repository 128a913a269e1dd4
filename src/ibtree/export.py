"""Writers: abstractions out as JSON documents, all-or-nothing.

Every writer goes through :class:`StagedOutputs`, which writes each file beside its target
under a temporary name and renames them all only when every one was written: a failure
leaves no partial output.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from .abstraction import Abstraction
from .errors import InputError

__all__ = ["StagedOutputs", "abstraction_document", "json_number", "ABSTRACTION_FORMAT"]

ABSTRACTION_FORMAT = "ibtree.abstraction/1"


def json_number(value: float) -> float | None:
    """A float for JSON: ``None`` for inf or NaN (JSON has no such numbers).

    >>> json_number(1.5), json_number(float("inf"))
    (1.5, None)
    """
    value = float(value)
    return value if math.isfinite(value) else None


def abstraction_document(abstraction: Abstraction) -> dict:
    """The ``ibtree.abstraction/1`` JSON document of an abstraction.

    Returns
    -------
    dict
        ``{"format", "algorithm", "beta" (None for inf), "shape", "depth", "leaves"
        (sorted rows [level, i0, ...]), "metrics": {I_TX, I_TY, I_XY, H_X, lagrangian,
        n_leaves, n_cells}}``, measures in bits.
    """
    return {
        "format": ABSTRACTION_FORMAT,
        "algorithm": abstraction.algorithm,
        "beta": json_number(abstraction.beta),
        "shape": list(abstraction.shape),
        "depth": abstraction.depth,
        "leaves": abstraction.leaves.tolist(),
        "metrics": {
            key: (int(value) if key.startswith("n_") else float(value))
            for key, value in abstraction.metrics.items()
        },
    }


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
        handle, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=folder)
        os.close(handle)
        temporary = Path(name)
        self._pending.append((temporary, target))
        return temporary

    def write_json(self, target, document: dict) -> None:
        """Stage a JSON document (strict JSON: no NaN or inf)."""
        text = json.dumps(document, allow_nan=False, separators=(",", ":"))
        self.path_for(target).write_text(text + "\n", encoding="utf-8")

    def write_png(self, target, image: np.ndarray) -> None:
        """Stage an RGB or greyscale uint8 image as PNG."""
        from PIL import Image

        Image.fromarray(image).save(self.path_for(target), format="PNG")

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
