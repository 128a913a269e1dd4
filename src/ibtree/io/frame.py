"""Placement of a grid in a metric map frame (cell indices <-> map-frame metres).

Readers (:mod:`ibtree.io`) produce a :class:`Frame` for formats that carry one (ROS,
OctoMap); abstractions may hold it (:attr:`ibtree.core.abstraction.Abstraction.frame`) and
writers use it for map-frame coordinates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["Frame", "cell_frame"]


@dataclass(frozen=True)
class Frame:
    """Placement of the grid in a metric map frame.

    Attributes
    ----------
    resolution : float
        Cell edge length in metres.
    origin : tuple of float
        Map-frame coordinates (metres) of the lower corner of the grid on every map axis, in
        (x, y[, z]) order. For a ROS map this is the lower-left corner of the lower-left
        pixel, the YAML's ``origin[:2]``.
    yaw : float, optional
        The map's rotation about z in radians (ROS ``origin[2]``). Kept and written back, but
        not applied to coordinates: like map_server and most of ROS, boxes are axis-aligned
        at ``origin``.
    image_rows : bool, optional
        True for 2-D grids in image order: array axis 0 counts rows from the top (largest y)
        down and axis 1 columns along +x, so cell ``(row, col)`` spans
        ``x in origin_x + [col, col + 1) * resolution`` and
        ``y in origin_y + [H - row - 1, H - row) * resolution`` with ``H = shape[0]``.
        False: array axis ``j`` runs along map axis ``j`` (x, y, z) from ``origin``.
    shape : tuple of int, optional
        Grid shape (needed to flip rows when ``image_rows``).

    Examples
    --------
    >>> frame = Frame(0.5, (10.0, 20.0), image_rows=True, shape=(4, 6))
    >>> lower, upper = frame.boxes([[0, 0]], [[1, 1]])   # the top-left cell
    >>> lower.tolist(), upper.tolist()
    ([[10.0, 21.5]], [[10.5, 22.0]])
    """

    resolution: float
    origin: tuple[float, ...]
    yaw: float = 0.0
    image_rows: bool = False
    shape: tuple[int, ...] | None = None

    def boxes(self, lower, upper) -> tuple[np.ndarray, np.ndarray]:
        """Map-frame boxes of cell-index boxes.

        Parameters
        ----------
        lower, upper : array_like of int, shape (n, d)
            Boxes ``lower <= index < upper`` in array axis order (as from
            :meth:`~ibtree.core.abstraction.Abstraction.leaf_boxes`).

        Returns
        -------
        minimum, maximum : ndarray of float64, shape (n, d)
            Corners in metres, in map axis order (x, y[, z]).
        """
        lower = np.asarray(lower, dtype=np.float64)
        upper = np.asarray(upper, dtype=np.float64)
        if lower.ndim != 2 or lower.shape[1] != len(self.origin):
            raise InputError(f"frame: boxes need {len(self.origin)} coordinates per row, got shape {lower.shape}")
        origin = np.asarray(self.origin, dtype=np.float64)
        if self.image_rows:
            height = float(self.shape[0])
            # Columns run along +x; rows run down from the top edge y = origin_y + H * res.
            low = np.column_stack([lower[:, 1], height - upper[:, 0]])
            high = np.column_stack([upper[:, 1], height - lower[:, 0]])
        else:
            low, high = lower, upper
        return origin + low * self.resolution, origin + high * self.resolution

    def to_document(self) -> dict:
        """The frame for JSON: ``resolution``, ``origin`` as the source gives it, ``axes``.

        2-D frames give ``origin = [x, y, yaw]`` (as in a ROS YAML), 3-D ones ``[x, y, z]``;
        ``axes`` names the map direction of every array axis (``"-y"``: rows run down). A
        1-D or 3-D frame with a non-zero yaw also gets ``"yaw"``.
        """
        origin = [float(v) for v in self.origin]
        if len(origin) == 2:
            origin.append(float(self.yaw))
        if self.image_rows:
            axes = ["-y", "x"]
        else:
            axes = ["x", "y", "z"][: len(self.origin)]
        document = {"resolution": float(self.resolution), "origin": origin, "axes": axes}
        if len(self.origin) != 2 and self.yaw != 0:
            document["yaw"] = float(self.yaw)
        return document

    @classmethod
    def from_document(cls, document: dict, shape) -> Frame:
        """The frame of a :meth:`to_document` dict, for a grid of ``shape``.

        Raises :class:`~ibtree.errors.InputError` for a malformed document.

        >>> frame = Frame(0.5, (10.0, 20.0), yaw=0.25, image_rows=True, shape=(4, 6))
        >>> Frame.from_document(frame.to_document(), (4, 6)) == frame
        True
        """
        shape = tuple(int(s) for s in shape)
        if not isinstance(document, dict) or not all(key in document for key in ("resolution", "origin", "axes")):
            raise InputError(f"frame: expected resolution, origin and axes, got {_brief(document)}")
        resolution = _number(document["resolution"], "frame.resolution")
        if not resolution > 0:
            raise InputError(f"frame.resolution: expected a number > 0, got {resolution!r}")
        origin, axes = document["origin"], document["axes"]
        if not isinstance(origin, list) or not 1 <= len(origin) <= 3:
            raise InputError(f"frame.origin: expected a list of 1 to 3 numbers, got {_brief(origin)}")
        origin = [_number(v, "frame.origin") for v in origin]
        if not isinstance(axes, list) or not all(isinstance(a, str) for a in axes) or not 1 <= len(axes) <= 3:
            raise InputError(f"frame.axes: expected a list of axis names, got {_brief(axes)}")
        yaw = _number(document.get("yaw", 0.0), "frame.yaw")
        image_rows = axes == ["-y", "x"]
        if not image_rows and axes != ["x", "y", "z"][: len(axes)]:
            raise InputError(f"frame.axes: expected ['-y', 'x'] or ['x', 'y', 'z'][:d], got {_brief(axes)}")
        if image_rows or len(origin) == 3 and len(axes) == 2:
            if len(origin) != 3:
                raise InputError(f"frame: a 2-D origin is [x, y, yaw], got {origin!r}")
            yaw = origin[2]
            origin = origin[:2]
        if len(origin) != len(shape) or len(axes) != len(shape):
            raise InputError(f"frame: {len(origin)}-D origin for a {len(shape)}-D grid")
        return cls(resolution, tuple(origin), yaw=yaw, image_rows=image_rows, shape=shape)


def _brief(value) -> str:
    text = repr(value) if isinstance(value, (int, float, str, type(None))) else type(value).__name__
    return text if len(text) <= 60 else text[:57] + "..."


def _number(value, field: str) -> float:
    """A finite JSON number (not a bool) as a float, or :class:`InputError` naming ``field``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{field}: expected a number, got {_brief(value)}")
    try:
        number = float(value)
    except OverflowError:
        number = math.inf
    if not math.isfinite(number):
        raise InputError(f"{field}: expected a finite number, got {_brief(value)}")
    return number


def cell_frame(shape) -> Frame:
    """The frame of a map without one: unit cells, image order, origin at the lower left.

    >>> cell_frame((3, 4)).boxes([[0, 0]], [[1, 1]])[0].tolist()   # the top-left cell
    [[0.0, 2.0]]
    """
    shape = tuple(int(s) for s in shape)
    return Frame(1.0, (0.0, 0.0), image_rows=True, shape=shape)
