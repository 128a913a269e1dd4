"""MovingAI benchmark scenarios: the ``.scen`` files that go with ``.map`` grids.

A scenario file (version 1) starts with ``version 1`` (older files: ``version 1.0``) and then
holds one query per line, fields separated by tabs or spaces::

    bucket  map  map_width  map_height  start_x  start_y  goal_x  goal_y  optimal_length

MovingAI's ``(x, y)`` is (column, row) with row 0 the first row of the ``.map`` file; here
every coordinate is turned into a cell index ``(row, column)`` in array axis order, as
everywhere in ibtree. ``optimal_length`` is the length of a shortest 8-connected path with
cost 1 straight and sqrt(2) diagonal and no corner cutting. Current files print it with six
significant digits (``%g``); older ones with two decimals, which :attr:`ScenarioSet.tolerance`
accounts for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["ScenarioSet", "read_scenarios"]

#: Relative precision of a length printed with six significant digits (half a unit in the
#: sixth digit is at most 5e-6 of the value; 1e-5 leaves room for the writer's rounding).
SIGNIFICANT_TOLERANCE = 1e-5
#: Absolute precision of a length printed with two decimals.
FIXED_TOLERANCE = 0.005
#: Largest map side a scenario may give (2**31 - 1: a cell index fits 32 bits).
MAX_SIDE = 2**31 - 1


@dataclass(frozen=True, eq=False)
class ScenarioSet:
    """The scenarios of one ``.scen`` file.

    Attributes
    ----------
    path : Path
        The file read.
    map_name : str
        The map the lines name (as written, e.g. ``maps/dao/arena.map``).
    map_shape : tuple of int
        ``(height, width)`` that the lines give for the map.
    bucket : ndarray of int64, shape (n,)
    start, goal : ndarray of int64, shape (n, 2)
        Cell indices ``(row, column)``.
    optimal : ndarray of float64, shape (n,)
        The file's optimal lengths.
    tolerance : ndarray of float64, shape (n,)
        How far from ``optimal`` the true length can be given the digits printed:
        ``1e-5 * optimal`` (six significant digits) or ``0.005`` (files whose lengths all
        have exactly two decimals).
    line : ndarray of int64, shape (n,)
        Line number (1-based) of every scenario, for messages.
    """

    path: Path
    map_name: str
    map_shape: tuple[int, int]
    bucket: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    optimal: np.ndarray
    tolerance: np.ndarray
    line: np.ndarray

    def __len__(self) -> int:
        return int(self.bucket.shape[0])

    def map_path(self) -> Path:
        """The map beside the ``.scen`` file: its folder joined with the basename of
        :attr:`map_name`."""
        return self.path.parent / Path(self.map_name.replace("\\", "/")).name

    def head(self, limit: int | None) -> ScenarioSet:
        """The first ``limit`` scenarios (all of them for None)."""
        if limit is None or limit >= len(self):
            return self
        keep = slice(0, int(limit))
        return ScenarioSet(
            self.path,
            self.map_name,
            self.map_shape,
            self.bucket[keep],
            self.start[keep],
            self.goal[keep],
            self.optimal[keep],
            self.tolerance[keep],
            self.line[keep],
        )

    def check_map(self, shape, source: str = "the map") -> None:
        """Raise :class:`InputError` if the map's shape is not the one the lines give."""
        if tuple(shape) != self.map_shape:
            height, width = self.map_shape
            raise InputError(
                f"{self.path}: its scenarios are for a map of width {width} and height {height}, "
                f"but {source} is {shape[1]} wide and {shape[0]} high"
            )


def read_scenarios(path) -> ScenarioSet:
    r"""Read a MovingAI ``.scen`` file (version 1).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    ScenarioSet

    Raises
    ------
    InputError
        A missing file, a bad version line, a line without nine fields or with fields that
        are not numbers, coordinates outside the map size the line gives, lines naming
        different maps or map sizes, or no scenario at all.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "tiny.map.scen"
    >>> _ = path.write_text("version 1\n0\ttiny.map\t3\t2\t0\t1\t2\t0\t2.41421\n")
    >>> scenarios = read_scenarios(path)
    >>> scenarios.start.tolist(), scenarios.goal.tolist(), scenarios.map_shape
    ([[1, 0]], [[0, 2]], (2, 3))
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    try:
        text = path.read_bytes().decode("ascii")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a MovingAI .scen file (not ASCII text)") from None
    except OSError as error:
        raise InputError(f"{path}: cannot read ({error.strerror})") from None
    lines = text.replace("\r\n", "\n").split("\n")
    version = lines[0].split() if lines else []
    if len(version) != 2 or version[0] != "version" or version[1] not in ("1", "1.0"):
        raise InputError(f"{path}: line 1 should be 'version 1', got {lines[0][:40]!r}")
    buckets, coordinates, lengths, texts, numbers = [], [], [], [], []
    map_name = None
    sizes = None
    for number, line in enumerate(lines[1:], start=2):
        fields = line.split()
        if not fields:
            continue
        if len(fields) != 9:
            raise InputError(f"{path}: line {number} has {len(fields)} fields, a scenario has 9")
        try:
            bucket = int(fields[0])
            values = [int(v) for v in fields[2:8]]
            length = float(fields[8])
        except ValueError:
            raise InputError(
                f"{path}: line {number}: bucket, sizes and coordinates must be integers, the length a number"
            ) from None
        if not math.isfinite(length) or length < 0:
            raise InputError(f"{path}: line {number}: the optimal length must be a finite number >= 0")
        width, height, start_x, start_y, goal_x, goal_y = values
        if width < 1 or height < 1:
            raise InputError(f"{path}: line {number}: map width and height must be >= 1")
        if width > MAX_SIDE or height > MAX_SIDE or not -(2**63) <= bucket < 2**63:
            raise InputError(
                f"{path}: line {number}: the bucket must fit 64 bits and the map sides be at most {MAX_SIDE}"
            )
        if map_name is None:
            map_name, sizes = fields[1], (height, width)
        elif fields[1] != map_name or (height, width) != sizes:
            raise InputError(
                f"{path}: line {number} names map {fields[1]} ({width} x {height}), earlier lines "
                f"{map_name} ({sizes[1]} x {sizes[0]}); one map per file"
            )
        for what, x, y in (("start", start_x, start_y), ("goal", goal_x, goal_y)):
            if not (0 <= x < width and 0 <= y < height):
                raise InputError(f"{path}: line {number}: {what} (x {x}, y {y}) is outside the {width} x {height} map")
        buckets.append(bucket)
        coordinates.append((start_y, start_x, goal_y, goal_x))
        lengths.append(length)
        texts.append(fields[8])
        numbers.append(number)
    if map_name is None:
        raise InputError(f"{path}: no scenario lines")
    coordinates = np.array(coordinates, dtype=np.int64)
    optimal = np.array(lengths, dtype=np.float64)
    # Older files print every length with exactly two decimals ("446.00"); current ones use
    # six significant digits and drop trailing zeros ("6", "4.41421").
    fixed = all("." in t and len(t.split(".")[1]) == 2 for t in texts)
    tolerance = np.full_like(optimal, FIXED_TOLERANCE) if fixed else SIGNIFICANT_TOLERANCE * optimal
    return ScenarioSet(
        path=path,
        map_name=map_name,
        map_shape=sizes,
        bucket=np.array(buckets, dtype=np.int64),
        start=coordinates[:, :2].copy(),
        goal=coordinates[:, 2:].copy(),
        optimal=optimal,
        tolerance=tolerance,
        line=np.array(numbers, dtype=np.int64),
    )
