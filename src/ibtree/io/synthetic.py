"""Synthetic maps: a smooth occupancy field with rooms and discs, any size, written to zarr
block by block (for tests and benchmarks of maps past memory)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import InputError
from .rasters import check_raster_shape

__all__ = ["SYNTH_SPACING", "default_store_chunk", "synthetic_block", "write_synthetic_zarr"]


#: Lattice spacing in cells of the synthetic field's coarse noise (:func:`synthetic_block`).
SYNTH_SPACING = 64


# -- synthetic maps ----------------------------------------------------------------------------
def synthetic_block(shape, lower, upper, *, seed: int = 0) -> np.ndarray:
    """One box of the smooth random occupancy field of a map of ``shape``, as uint8.

    The field is coarse Gaussian noise on a lattice of spacing :data:`SYNTH_SPACING` cells
    (standard deviation 3), interpolated multilinearly at every cell and passed through a
    sigmoid: ``p = 1 / (1 + exp(-field))``, stored as ``round(255 p)``. Every cell's value
    depends only on its global index and the seed, so boxes evaluated separately join
    seamlessly and the map is the same however it is cut.

    Parameters
    ----------
    shape : tuple of int
        Shape of the whole map (1 to 3 D).
    lower, upper : sequence of int
        The box ``lower <= index < upper``.
    seed : int, optional

    Returns
    -------
    ndarray of uint8, shape ``upper - lower``

    Examples
    --------
    >>> whole = synthetic_block((100, 90), (0, 0), (100, 90), seed=3)
    >>> part = synthetic_block((100, 90), (30, 64), (70, 90), seed=3)
    >>> bool((whole[30:70, 64:90] == part).all())
    True
    """
    shape = tuple(int(s) for s in shape)
    lattice_shape = tuple((s - 1) // SYNTH_SPACING + 2 for s in shape)
    lattice = np.random.default_rng(seed).normal(size=lattice_shape) * 3.0
    field = lattice
    for axis, (a, b) in enumerate(zip(lower, upper)):
        position = np.arange(a, b, dtype=np.float64) / SYNTH_SPACING
        base = np.floor(position).astype(np.intp)
        fraction = (position - base).reshape((-1,) + (1,) * (len(shape) - 1 - axis))
        field = np.take(field, base, axis=axis) * (1.0 - fraction) + np.take(field, base + 1, axis=axis) * fraction
    occupancy = 1.0 / (1.0 + np.exp(-field))
    return np.rint(occupancy * 255.0).astype(np.uint8)


def default_store_chunk(ndim: int) -> int:
    """Zarr chunk side of :func:`write_synthetic_zarr`: 1 MiB of uint8 per chunk (2-D: 1024)."""
    return 1 << (20 // ndim)


def write_synthetic_zarr(path, shape, *, seed: int = 0, chunk: int | None = None) -> None:
    """Write the synthetic map of :func:`synthetic_block` as a zarr group, chunk by chunk.

    Memory stays at a few zarr chunks, whatever the map size. The group holds ``occupancy``
    (uint8, ``p = v / 255``) and the attribute ``ibtree`` describing it. The store is built
    under a temporary name beside ``path`` and renamed when complete.

    Parameters
    ----------
    path : str or Path
        A ``.zarr`` path that must not exist yet.
    shape : tuple of int
        1 to 3 sides >= 1.
    seed : int, optional
    chunk : int, optional
        Side of the zarr chunks (default :func:`default_store_chunk`).
    """
    import secrets
    import shutil

    import zarr

    shape = tuple(int(s) for s in shape)
    check_raster_shape(shape, "--shape")
    path = Path(path)
    if path.suffix.lower() != ".zarr":
        raise InputError(f"{path}: the output must be a .zarr store")
    if path.exists():
        raise InputError(f"{path}: exists already; remove it or choose another path")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(f"{path}: cannot write: folder {str(folder)!r} does not exist")
    side = chunk or default_store_chunk(len(shape))
    chunks = tuple(min(side, s) for s in shape)
    temporary = folder / f".{path.name}.{secrets.token_hex(4)}.part"
    try:
        group = zarr.open_group(str(temporary), mode="w-")
        group.attrs["ibtree"] = {
            "format": "ibtree.synth/1",
            "seed": int(seed),
            "spacing": SYNTH_SPACING,
            "occupancy": "uint8, p(y=1|x) = value / 255",
        }
        array = group.create_array("occupancy", shape=shape, chunks=chunks, dtype="uint8")
        for index in np.ndindex(*[math.ceil(s / c) for s, c in zip(shape, chunks)]):
            lower = tuple(i * c for i, c in zip(index, chunks))
            upper = tuple(min(a + c, s) for a, c, s in zip(lower, chunks, shape))
            array[tuple(slice(a, b) for a, b in zip(lower, upper))] = synthetic_block(shape, lower, upper, seed=seed)
        temporary.rename(path)
    except BaseException:
        shutil.rmtree(temporary, ignore_errors=True)
        raise
