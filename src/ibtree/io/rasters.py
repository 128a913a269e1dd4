"""Maps read window by window (zarr, GeoTIFF, any array), for the chunked solve.

The chunked solve of :mod:`ibtree.scale` never holds a whole map: it asks a *raster
source* for one box of cells at a time. A source knows the grid shape and returns, for a box
``lower <= index < upper``, the cells' occupancy ``p(y=1|x)``, their (unnormalised) prior
weights and which of them are known, validated as the in-memory readers of :mod:`ibtree.io`
validate whole maps. Sources hold only paths and names, so they pickle cheaply to Dask
workers, which read their own windows.

Value convention (zarr and GeoTIFF alike; these are data arrays, not pictures):

==============  ================================================================
dtype           meaning
==============  ================================================================
``uint8``       ``p(y=1|x) = v / 255`` (the occupancy stored as a byte, 255 = occupied)
float 16/32/64  ``p(y=1|x) = v``, checked to lie in [0, 1]
==============  ================================================================

Greyscale *images* (``.png``, ``.pgm`` read by :func:`ibtree.io.read_image`) use the opposite
convention, dark = occupied, as map_server does; a ``.tif`` is read as such an image unless the
chunked engine is asked for (``ibtree solve MAP.tif --chunk C`` or ``--scheduler``).

A zarr map is a group holding ``occupancy`` (1 to 3 D) and optionally, with the same shape,
``prior`` (non-negative weights p(x), any scale: they are normalised over the whole map) and
``known`` (bool or 0/1 integers; False = nobody observed the cell). A bare zarr array is read
as ``occupancy``. A GeoTIFF's band 1 is the occupancy; its nodata value (or its mask) marks
unknown cells. Unknown cells follow the readers' policy (:data:`ibtree.io.UNKNOWN_POLICIES`):
``"ignore"`` gives them weight 0, ``"uncertain"`` keeps their weight with ``p = 0.5``.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from ..errors import InputError
from .frame import Frame
from .limits import check_cells, resolve_max_cells
from .mapdata import check_unknown, first_line
from .mask_runs import source_known_runs
from .tiff_tags import tiff_block_byte_counts, tiff_samples_per_pixel
from .zarr_chunks import boxes_meeting, stored_chunk_boxes, uncovered_ranges

__all__ = [
    "MAX_TIFF_BANDS",
    "MAX_ZARR_CHUNKS",
    "ArraySource",
    "GeoTiffSource",
    "RasterSource",
    "ZarrSource",
    "check_raster_shape",
    "open_raster",
    "tiff_samples_per_pixel",
]


def _box_text(lower, upper) -> str:
    return "[" + ", ".join(f"{a}:{b}" for a, b in zip(lower, upper)) + ")"


class RasterSource:
    """A map read box by box. Subclasses implement :meth:`read_raw`.

    Attributes
    ----------
    shape : tuple of int
        Grid shape (1 to 3 dimensions).
    source : str
        Where the map comes from (for messages).
    unknown : {"ignore", "uncertain"}
        Policy for unknown cells.
    frame : ibtree.io.Frame or None
        Map frame, when the format has one (GeoTIFF).
    """

    shape: tuple[int, ...]
    source: str
    unknown: str = "ignore"
    frame = None

    def read_raw(self, lower, upper):
        """``(occupancy, prior, known)`` of a box as stored (prior and known may be None)."""
        raise NotImplementedError

    @property
    def has_weights(self) -> bool:
        """True when some cells may weigh differently from others (a prior or a known mask)."""
        raise NotImplementedError

    @property
    def has_known(self) -> bool:
        """True when the map has a known mask (some cells may be unknown)."""
        raise NotImplementedError

    def constant_boxes(self, side: int) -> np.ndarray | None:
        """Which boxes of side ``side`` hold the same cells throughout, known without reading.

        Returns
        -------
        ndarray of bool, shape ``ceil(shape / side)``, or None
            True for a box (cells ``i * side <= x < (i + 1) * side``, cropped to the grid)
            whose every cell reads as the same occupancy, prior and known value, the same
            for every True box: a zarr map's boxes without a stored chunk (they read as the
            fill values). None when the source cannot tell (the default).
        """
        return None

    def constant_rows(self) -> tuple[np.ndarray, np.ndarray, bool] | None:
        """Ranges of axis 0 whose known mask is one value, known without reading it.

        Returns
        -------
        (starts, stops, value) or None
            Sorted, disjoint ranges ``starts[i] <= row < stops[i]`` (int64 arrays) where every
            cell's known bit is ``value``; None when the source cannot tell (the default).
        """
        return None

    def stored_columns(self, start: int, stop: int) -> tuple[np.ndarray, np.ndarray] | None:
        """A 2-D map's columns where rows ``start <= row < stop`` may hold other than the
        known value of :meth:`constant_rows`: sorted disjoint ranges ``(starts, stops)``; the
        other columns hold that value. None when the source cannot tell (the default)."""
        return None

    def read_known(self, lower, upper) -> np.ndarray:
        """The known mask of the box ``lower <= index < upper`` (bool, True = observed).

        The default reads the whole box (:meth:`read_raw`); sources override it to read the
        mask alone.
        """
        lower = tuple(int(v) for v in lower)
        upper = tuple(int(v) for v in upper)
        known = self.read_raw(lower, upper)[2]
        if known is None:
            return np.ones(tuple(b - a for a, b in zip(lower, upper)), dtype=bool)
        return np.asarray(known) != 0

    def known_runs(self, slab_cells: int = 1 << 22) -> dict | None:
        """The whole known mask as run lengths in C order, read in slabs of whole rows.

        The format of :func:`ibtree.export.mask_runs` (``{"encoding": "runs", "order": "C",
        "first": bool, "runs": [...]}``; ``None`` when every cell is known), built slab by
        slab (about ``slab_cells`` cells each, at least one row along axis 0), so memory
        is one slab plus the runs themselves, however large the map.

        Examples
        --------
        >>> known = np.array([[1, 1, 0], [0, 0, 1]], dtype=bool)
        >>> ArraySource(np.zeros((2, 3)), known=known).known_runs(slab_cells=1)["runs"]
        [2, 3, 1]
        >>> ArraySource(np.zeros((2, 3))).known_runs() is None
        True
        """
        return source_known_runs(self, slab_cells)

    def read(self, lower, upper) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Validated occupancy and weights of the box ``lower <= index < upper``.

        Parameters
        ----------
        lower, upper : sequence of int, length d

        Returns
        -------
        occupancy : ndarray of float64, shape ``upper - lower``
            ``p(y=1|x)`` in [0, 1] (0.5 on unknown cells under ``"uncertain"``).
        weight : ndarray of float64, same shape, or None
            Unnormalised prior weights (0 on unknown cells under ``"ignore"``); None means
            every cell weighs 1.
        known : ndarray of bool, same shape, or None
            False where nobody observed the cell; None means every cell is known.

        Raises
        ------
        InputError
            NaN, infinite or out-of-range values, naming the global index of the first one.
        """
        lower = tuple(int(v) for v in lower)
        upper = tuple(int(v) for v in upper)
        occupancy_raw, prior_raw, known_raw = self.read_raw(lower, upper)
        occupancy = _occupancy_values(np.asarray(occupancy_raw), self.source, lower)
        weight = None
        if prior_raw is not None:
            weight = np.asarray(prior_raw, dtype=np.float64)
            _check_block(weight, f"{self.source}: prior", lower, low=0.0, high=math.inf)
        known = None
        if known_raw is not None:
            known = np.asarray(known_raw) != 0
            if known.all():
                known = None
            else:
                if self.unknown == "ignore":
                    weight = known.astype(np.float64) if weight is None else np.where(known, weight, 0.0)
                else:
                    occupancy = np.where(known, occupancy, 0.5)
        # A new array nobody else holds: read-only, so that a Problem keeps it without a copy.
        if not np.shares_memory(occupancy, occupancy_raw):
            occupancy.flags.writeable = False
        return occupancy, weight, known


def _covered_columns(lower, upper, start: int, stop: int, width: int):
    """Column ranges covered by the boxes meeting rows ``[start, stop)``, merged and sorted."""
    meets = (lower[:, 0] < stop) & (upper[:, 0] > start)
    gap_starts, gap_stops = uncovered_ranges(lower[meets, 1], upper[meets, 1], width)
    edges = np.concatenate([[0], gap_stops]), np.concatenate([gap_starts, [width]])
    keep = edges[1] > edges[0]
    return edges[0][keep], edges[1][keep]


def _occupancy_values(raw: np.ndarray, source: str, lower) -> np.ndarray:
    if raw.dtype == np.uint8:
        return np.divide(raw, 255.0)  # float64 in one pass (the cast of a byte is exact)
    values = np.asarray(raw, dtype=np.float64)
    _check_block(values, f"{source}: occupancy", lower, low=0.0, high=1.0)
    return values


def _check_block(values: np.ndarray, name: str, lower, *, low: float, high: float) -> None:
    """Raise :class:`InputError` at the first non-finite value or one outside [low, high]."""
    bad = ~np.isfinite(values)
    if not bad.any():
        if values.size and (values.min() >= low and values.max() <= high):
            return
        bad = (values < low) | (values > high)
    where = np.argwhere(bad)[0]
    index = tuple(int(i + o) for i, o in zip(where, lower))
    what = "outside [0, 1]" if high == 1.0 else "negative"
    value = float(values[tuple(where)])
    if not np.isfinite(value):
        what = "NaN or infinite"
    raise InputError(f"{name}: value {value!r} {what} at index {index}")


def _check_dtype(dtype, name: str, *, occupancy: bool) -> None:
    dtype = np.dtype(dtype)
    if occupancy:
        if dtype == np.uint8 or np.issubdtype(dtype, np.floating):
            return
        raise InputError(
            f"{name}: dtype {dtype} is not an occupancy; expected uint8 (p = v / 255) or float (p in [0, 1])"
        )
    if np.issubdtype(dtype, np.bool_) or np.issubdtype(dtype, np.integer) or np.issubdtype(dtype, np.floating):
        return
    raise InputError(f"{name}: dtype {dtype} is not numeric")


def check_raster_shape(shape: tuple[int, ...], name: str) -> None:
    """Refuse a grid shape that is not 1 to 3 non-empty axes (``name``: where it came from)."""
    if not 1 <= len(shape) <= 3:
        raise InputError(f"{name}: a map needs 1 to 3 dimensions, got shape {shape}")
    if min(shape) == 0:
        raise InputError(f"{name}: the map is empty (shape {shape})")


class ArraySource(RasterSource):
    """Any array-like with ``shape``, ``dtype`` and slicing (numpy, zarr, dask.array, h5py).

    Parameters
    ----------
    occupancy : array_like, shape grid
        uint8 (``p = v / 255``) or float ``p`` in [0, 1].
    prior : array_like, shape grid, optional
        Non-negative weights, any scale.
    known : array_like of bool, shape grid, optional
    unknown : {"ignore", "uncertain"}, optional
    source : str, optional
        A name for messages.

    Examples
    --------
    >>> source = ArraySource(np.array([[0, 255], [51, 255]], dtype=np.uint8))
    >>> occupancy, weight, known = source.read((1, 0), (2, 2))
    >>> occupancy.tolist(), weight, known
    ([[0.2, 1.0]], None, None)
    """

    def __init__(self, occupancy, prior=None, known=None, *, unknown: str = "ignore", source: str = "array"):
        self.source = source
        self.shape = tuple(int(s) for s in occupancy.shape)
        check_raster_shape(self.shape, source)
        _check_dtype(occupancy.dtype, f"{source}: occupancy", occupancy=True)
        for name, array in (("prior", prior), ("known", known)):
            if array is not None:
                if tuple(array.shape) != self.shape:
                    raise InputError(f"{source}: {name} has shape {tuple(array.shape)}, the occupancy {self.shape}")
                _check_dtype(array.dtype, f"{source}: {name}", occupancy=False)
        check_unknown(unknown)
        self.unknown = unknown
        self._arrays = (occupancy, prior, known)

    @property
    def has_weights(self) -> bool:
        return self._arrays[1] is not None or self._arrays[2] is not None

    @property
    def has_known(self) -> bool:
        return self._open()[2] is not None

    def read_known(self, lower, upper) -> np.ndarray:
        known = self._open()[2]
        box = tuple(slice(int(a), int(b)) for a, b in zip(lower, upper))
        if known is None:
            return np.ones(tuple(s.stop - s.start for s in box), dtype=bool)
        return np.asarray(known[box]) != 0

    def _open(self):
        return self._arrays

    def read_raw(self, lower, upper):
        box = tuple(slice(a, b) for a, b in zip(lower, upper))
        return tuple(None if array is None else np.asarray(array[box]) for array in self._open())


class ZarrSource(ArraySource):
    """A zarr map: a group with ``occupancy`` [, ``prior``, ``known``], or a bare array.

    Only the path and the array names are pickled (for Dask workers); each process opens
    the store itself.

    Parameters
    ----------
    path : str or Path
    unknown : {"ignore", "uncertain"}, optional
    """

    def __init__(self, path, *, unknown: str = "ignore", max_cells: int | None = None):
        self.path = str(path)
        arrays, names = self._open_arrays()
        self._names = names
        super().__init__(*arrays, unknown=unknown, source=self.path)
        budget = resolve_max_cells(max_cells)
        for name, array in zip(names, arrays):
            if array is not None:
                chunks = tuple(int(c) for c in getattr(array, "chunks", array.shape))
                check_cells(self.path, chunks, budget, what=f"a chunk of {name or 'the array'} (read whole)")
                count = math.prod(-(-int(n) // max(c, 1)) for n, c in zip(array.shape, chunks))
                if count > MAX_ZARR_CHUNKS:
                    # Each chunk is a file read and decoded on its own: billions of tiny chunks
                    # would keep a solve reading for days.
                    raise InputError(
                        f"{self.path}: {name or 'the array'} is stored in {count} chunks of {list(chunks)} cells; "
                        f"at most {MAX_ZARR_CHUNKS} chunks (store it in larger chunks)"
                    )
        self._arrays = None

    def _open_arrays(self):
        import zarr

        path = Path(self.path)
        if not path.exists():
            raise InputError(f"{path}: no such zarr store")
        try:
            with warnings.catch_warnings():
                # zarr warns about entries of a damaged store that it then skips (on opening
                # and on listing a group's members); the arrays it finds are validated below.
                warnings.simplefilter("ignore")
                node = zarr.open(store=str(path), mode="r")
                if isinstance(node, zarr.Array):
                    return (node, None, None), (None, None, None)
                members = set(node.array_keys())
                if "occupancy" not in members:
                    raise InputError(
                        f"{path}: the zarr group needs an array 'occupancy'; it has {sorted(members) or 'none'}"
                    )
                arrays = tuple(node[name] if name in members else None for name in ("occupancy", "prior", "known"))
        except InputError:
            raise
        except Exception as error:  # zarr raises many types for a damaged store
            raise InputError(f"{path}: cannot open as zarr ({first_line(error)})") from None
        names = tuple(name if name in members else None for name in ("occupancy", "prior", "known"))
        return arrays, names

    @property
    def has_weights(self) -> bool:
        return self._names[1] is not None or self._names[2] is not None

    @property
    def has_known(self) -> bool:
        return self._names[2] is not None

    def _open(self):
        if self._arrays is None:
            self._arrays = self._open_arrays()[0]
        return self._arrays

    def _stored(self):
        """Each array's stored chunk boxes (None for an absent array), from the listing."""
        if getattr(self, "_stored_boxes", None) is None:
            if not Path(self.path).is_dir():
                return None
            try:
                self._stored_boxes = [
                    None if array is None else stored_chunk_boxes(array, self.path) for array in self._open()
                ]
            except OSError as error:
                raise InputError(f"{self.path}: cannot list the zarr store ({first_line(error)})") from None
        return self._stored_boxes

    def constant_boxes(self, side: int) -> np.ndarray | None:
        """The boxes meeting no stored chunk of any array: all fill values (see the base class)."""
        stored = self._stored()
        if stored is None:
            return None
        boxes = [pair for pair in stored if pair is not None]
        lower = np.concatenate([pair[0] for pair in boxes])
        upper = np.concatenate([pair[1] for pair in boxes])
        return ~boxes_meeting(lower, upper, self.shape, int(side))

    def constant_rows(self) -> tuple[np.ndarray, np.ndarray, bool] | None:
        """Rows meeting no stored chunk of ``known``: its fill value (see the base class)."""
        stored = self._stored()
        if stored is None or stored[2] is None:
            return None
        starts, stops = uncovered_ranges(stored[2][0][:, 0], stored[2][1][:, 0], self.shape[0])
        value = bool(np.asarray(self._open()[2].fill_value) != 0)
        return starts, stops, value

    def stored_columns(self, start: int, stop: int) -> tuple[np.ndarray, np.ndarray] | None:
        """The columns of the stored ``known`` chunks meeting these rows (see the base class)."""
        stored = self._stored()
        if stored is None or stored[2] is None or len(self.shape) != 2:
            return None
        return _covered_columns(*stored[2], start, stop, self.shape[1])

    def read_raw(self, lower, upper):
        try:
            return super().read_raw(lower, upper)
        except InputError:
            raise
        except Exception as error:  # zarr and its codecs raise many types for damaged chunks
            raise InputError(
                f"{self.path}: cannot read cells {_box_text(lower, upper)} ({first_line(error)})"
            ) from None

    def read_known(self, lower, upper) -> np.ndarray:
        try:
            return super().read_known(lower, upper)
        except InputError:
            raise
        except Exception as error:  # as read_raw
            raise InputError(
                f"{self.path}: cannot read cells {_box_text(lower, upper)} ({first_line(error)})"
            ) from None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_arrays"] = None
        state["_stored_boxes"] = None
        return state


class GeoTiffSource(RasterSource):
    """A GeoTIFF read through rasterio (the ``geotiff`` extra), window by window.

    Band 1 is the occupancy (uint8 ``p = v / 255`` or float ``p``); cells equal to the
    nodata value, or masked by the file's mask, are unknown. A north-up raster with square
    pixels gets a :class:`~ibtree.io.Frame` in the raster's CRS units (array row 0 = top).

    Parameters
    ----------
    path : str or Path
    unknown : {"ignore", "uncertain"}, optional
    """

    def __init__(self, path, *, unknown: str = "ignore", max_cells: int | None = None):
        self.path = str(path)
        self.source = self.path
        check_unknown(unknown)
        self.unknown = unknown
        try:
            import rasterio
        except ImportError:
            raise InputError(f"{path}: reading GeoTIFF needs rasterio: pip install 'ibtree[geotiff]'") from None
        if not Path(path).is_file():
            raise InputError(f"{path}: no such file")
        bands = tiff_samples_per_pixel(self.path)
        if bands is not None and bands > MAX_TIFF_BANDS:
            # GDAL builds every band on opening (some 1 KiB and 10 us each): refused first.
            raise InputError(
                f"{path}: the TIFF claims {bands} samples per pixel; a map has at most {MAX_TIFF_BANDS} bands"
            )
        try:
            with warnings.catch_warnings():
                # A TIFF without a geotransform is read without a frame (see below).
                warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)
                dataset = rasterio.open(self.path)
            with dataset:
                self.shape = (int(dataset.height), int(dataset.width))
                dtype = dataset.dtypes[0]
                flags = {flag.name for flag in dataset.mask_flag_enums[0]}
                self._masked = dataset.nodata is not None or flags != {"all_valid"}
                # Left-out (sparse) blocks read as nodata, or 0: one value, unless a mask band says more.
                self._sparse_uniform = flags <= {"all_valid", "nodata"}
                transform = dataset.transform
                block = tuple(int(b) for b in dataset.block_shapes[0])
        except (rasterio.errors.RasterioError, ValueError, TypeError, IndexError) as error:
            raise InputError(f"{path}: cannot read as GeoTIFF ({first_line(error)})") from None
        check_raster_shape(self.shape, self.path)
        check_cells(self.path, block, resolve_max_cells(max_cells), what="a block of band 1 (read whole)")
        _check_dtype(dtype, f"{self.path}: band 1", occupancy=True)
        if transform.b == 0 and transform.d == 0 and transform.a > 0 and math.isclose(transform.a, -transform.e):
            bottom = transform.f + transform.e * self.shape[0]
            self.frame = Frame(
                float(transform.a), (float(transform.c), float(bottom)), image_rows=True, shape=self.shape
            )

    @property
    def has_weights(self) -> bool:
        return self._masked

    @property
    def has_known(self) -> bool:
        return self._masked

    def _stored(self):
        """``(lower, upper)`` of the blocks the file stores (from its tags), or None."""
        if getattr(self, "_blocks", None) is None:
            found = tiff_block_byte_counts(self.path) if self._sparse_uniform else None
            self._blocks = False
            if found is not None and found[1].shape == tuple(-(-n // b) for n, b in zip(self.shape, found[0])):
                block = np.asarray(found[0], dtype=np.int64)
                lower = np.argwhere(found[1] > 0).astype(np.int64) * block
                self._blocks = (lower, np.minimum(lower + block, np.asarray(self.shape)))
        return self._blocks or None

    def stored_columns(self, start: int, stop: int) -> tuple[np.ndarray, np.ndarray] | None:
        """The columns of the stored blocks meeting these rows (see the base class)."""
        stored = self._stored()
        return None if stored is None or not self._masked else _covered_columns(*stored, start, stop, self.shape[1])

    def constant_boxes(self, side: int) -> np.ndarray | None:
        """The boxes meeting no stored block: all nodata (or 0) (see the base class)."""
        stored = self._stored()
        return None if stored is None else ~boxes_meeting(*stored, self.shape, int(side))

    def constant_rows(self) -> tuple[np.ndarray, np.ndarray, bool] | None:
        """Rows meeting no stored block: all nodata (unknown) if the file has one (see the base class)."""
        stored = self._stored()
        if stored is None or not self._masked:
            return None
        return (*uncovered_ranges(stored[0][:, 0], stored[1][:, 0], self.shape[0]), False)

    def read_raw(self, lower, upper):
        import rasterio
        from rasterio.windows import Window

        window = Window(lower[1], lower[0], upper[1] - lower[1], upper[0] - lower[0])
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)
                dataset = rasterio.open(self.path)
            with dataset:
                values = dataset.read(1, window=window)
                known = dataset.read_masks(1, window=window) if self._masked else None
        except (rasterio.errors.RasterioError, ValueError, TypeError, IndexError) as error:
            raise InputError(
                f"{self.path}: cannot read cells {_box_text(lower, upper)} ({first_line(error)})"
            ) from None
        return values, None, known


#: Chunks a zarr array may be stored in (2**24: a 20000 x 20000 map in chunks of 5 x 5 cells).
MAX_ZARR_CHUNKS = 2**24
#: Bands a GeoTIFF map may have (band 1 is read; TIFF allows 65535).
MAX_TIFF_BANDS = 256


def open_raster(path, *, unknown: str = "ignore", max_cells: int | None = None) -> RasterSource:
    """Open a map for the chunked solve by extension: ``.zarr`` or ``.tif``/``.tiff`` (GeoTIFF).

    The map itself is not limited by the cell budget (it is read window by window), but one
    chunk (zarr) or block (GeoTIFF) is read whole, so each must fit ``max_cells``.

    Raises
    ------
    InputError
        Unknown extension, missing store or array, wrong dtype or shape.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "map.zarr"
    >>> from ibtree.io.synthetic import write_synthetic_zarr
    >>> write_synthetic_zarr(path, (40, 30), seed=1)
    >>> open_raster(path).shape
    (40, 30)
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".zarr":
        return ZarrSource(path, unknown=unknown, max_cells=max_cells)
    if suffix in (".tif", ".tiff"):
        return GeoTiffSource(path, unknown=unknown, max_cells=max_cells)
    raise InputError(f"{path}: the chunked solve reads .zarr stores and GeoTIFF (.tif, .tiff) files")
