"""What every map reader returns (:class:`MapData`) and the checks the readers share.

Unknown space (ROS unknown pixels, OctoMap unknown voxels) is marked in ``MapData.known``
(False) whatever the policy, and stays unknown in every output. The policy only says what
the search sees there: by default those cells get ``p(x) = 0`` (``unknown="ignore"``); with
``unknown="uncertain"`` they keep their weight and get ``p(y=1|x) = 0.5``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from .frame import Frame

__all__ = ["MapData", "UNKNOWN_POLICIES", "apply_unknown", "check_numeric", "check_unknown", "first_line"]


#: What to do with unknown cells: ``"ignore"`` (p(x) = 0) or ``"uncertain"`` (p(y=1|x) = 0.5).
UNKNOWN_POLICIES = ("ignore", "uncertain")


@dataclass(frozen=True, eq=False)
class MapData:
    """A map read from a file.

    Exactly one of ``occupancy`` and ``p_y_given_x`` is set.

    Attributes
    ----------
    occupancy : ndarray of float64 or bool, shape grid, or None
        p(y=1|x) for binary maps; bool for maps whose cells are free or occupied (MovingAI,
        ROS trinary with unknown space ignored), kept at one byte a cell.
    p_y_given_x : ndarray of float64, shape (*grid, K), or None
        Class distributions for K-class maps.
    p_x : ndarray of float64, shape grid, or None
        Weights the map itself puts on cells (e.g. 0 on unknown space); None for uniform.
    frame : Frame or None
        Map frame, for formats that carry one.
    known : ndarray of bool, shape grid, or None
        False for cells nobody observed (ROS unknown pixels, OctoMap cells without a known
        voxel), under either unknown-space policy; None when every cell is known.
    source : str
        Where the map came from (for messages).
    meta : dict
        Format-specific extras (kept for writers that round-trip the format).
    """

    occupancy: np.ndarray | None = None
    p_y_given_x: np.ndarray | None = None
    p_x: np.ndarray | None = None
    frame: Frame | None = None
    source: str = ""
    meta: dict = field(default_factory=dict)
    known: np.ndarray | None = None

    @property
    def shape(self) -> tuple[int, ...]:
        """Grid shape."""
        if self.occupancy is not None:
            return tuple(self.occupancy.shape)
        return tuple(self.p_y_given_x.shape[:-1])

    @property
    def conditional(self) -> np.ndarray:
        """``p(y|x)`` of every cell, shape ``(*grid, K)`` (``[1 - p, p]`` for binary maps)."""
        if self.p_y_given_x is not None:
            return self.p_y_given_x
        return np.stack([1.0 - self.occupancy, self.occupancy], axis=-1)


def check_unknown(unknown: str) -> None:
    """Raise :class:`InputError` unless ``unknown`` is one of :data:`UNKNOWN_POLICIES`.

    >>> check_unknown("ignore")
    """
    if unknown not in UNKNOWN_POLICIES:
        raise InputError(f"unknown: expected one of {', '.join(UNKNOWN_POLICIES)}, got {unknown!r}")


def apply_unknown(occupancy, known, unknown: str, path: Path):
    """``(occupancy, p_x)`` under the unknown-space policy (``p_x`` None when all count).

    ``occupancy`` must already hold the policy's value on unknown cells.
    """
    if unknown == "uncertain" or known.all():
        return occupancy, None
    if not known.any():
        raise InputError(f"{path}: every cell is unknown; nothing to abstract (try --unknown uncertain)")
    return occupancy, known.astype(np.float64)


def check_numeric(array: np.ndarray, path: Path, name: str = "array") -> None:
    """Refuse an array that is not numbers or bools, naming ``path`` and the array."""
    if array.dtype == object or not (np.issubdtype(array.dtype, np.number) or array.dtype == bool):
        raise InputError(f"{path}: {name} is not numeric (dtype {array.dtype})")


def first_line(error: BaseException) -> str:
    """The first line of an error's message (its type name when it has none), for one-line messages."""
    text = str(error).strip().splitlines()
    return text[0] if text else type(error).__name__
