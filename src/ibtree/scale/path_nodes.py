"""The node table of a chunked beta-path: every node's critical value, in a zarr group."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from ..core.levels import level_shape
from ..errors import InputError
from .path_groups import ChunkGroups

__all__ = ["NodeTableWriter", "join_ties", "write_chunk_nodes", "write_top_nodes"]


class NodeTableWriter:
    """The critical value of every node of a chunked path, as a new zarr group.

    The group holds one float64 array ``level_k`` per level ``k = 0 .. depth - 1``, of the
    shape of that level's nodes that meet the grid (as :attr:`BetaPath.beta_star
    <ibtree.core.path.BetaPath.beta_star>`: node ``t`` is interior in the tree for ``beta``
    iff ``beta > beta*(t)``; ``inf``: never expanded), and the attribute ``ibtree`` with the
    format ``ibtree.nodes/1``, the algorithm, the shape, depth and chunk side. It is built
    under a temporary name beside ``path`` and renamed by :meth:`close`.
    """

    FORMAT = "ibtree.nodes/1"

    def __init__(self, path) -> None:
        self.path = Path(path)
        if self.path.suffix.lower() != ".zarr":
            raise InputError(f"{self.path}: the node table must be a .zarr store")
        if self.path.exists():
            raise InputError(f"{self.path}: exists already; remove it or choose another path")
        folder = self.path.parent if str(self.path.parent) else Path(".")
        if not folder.is_dir():
            raise InputError(f"{self.path}: cannot write: folder {str(folder)!r} does not exist")
        self.temporary = None

    def open(self, shape, depth: int, k0: int, attrs: dict) -> str:
        """Create the arrays (filled with inf); returns the temporary store's path."""
        import secrets

        import zarr

        self.temporary = self.path.parent / f".{self.path.name}.{secrets.token_hex(4)}.part"
        group = zarr.open_group(str(self.temporary), mode="w-")
        for level in range(depth):
            here = level_shape(shape, depth, level)
            chunks = here if level < k0 else tuple(min(s, 1 << (level - k0)) for s in here)
            group.create_array(f"level_{level}", shape=here, chunks=chunks, dtype="float64", fill_value=np.inf)
        group.attrs["ibtree"] = {"format": self.FORMAT, **attrs}
        return str(self.temporary)

    def close(self) -> None:
        self.temporary.rename(self.path)
        self.temporary = None

    def abort(self) -> None:
        if self.temporary is not None:
            shutil.rmtree(self.temporary, ignore_errors=True)
            self.temporary = None


def join_ties(values: np.ndarray, moved_from: np.ndarray, moved_to: np.ndarray) -> np.ndarray:
    """``values`` with every entry of ``moved_from`` (sorted) replaced by its ``moved_to``."""
    values = np.array(values, dtype=np.float64)
    if moved_from.size:
        flat = values.reshape(-1)
        where = np.minimum(np.searchsorted(moved_from, flat), moved_from.size - 1)
        hit = moved_from[where] == flat
        flat[hit] = moved_to[where[hit]]
    return values


def write_chunk_nodes(store, summary: ChunkGroups, root_value, k0, moved_from, moved_to) -> None:
    """Pass 2 for one chunk: its nodes' global critical values into the node table."""
    import zarr

    group = zarr.open_group(store, mode="r+")
    index = np.asarray(summary.index, dtype=np.int64)
    for j in range(summary.chain):  # the chain: one node a level, the chunk root's value
        level = k0 + j
        group[f"level_{level}"][tuple(int(i) for i in index << j)] = root_value
    if summary.beta_star is None:
        return
    for k, local in enumerate(summary.load_beta_star()):
        level = k0 + summary.chain + k
        values = join_ties(np.maximum(local, root_value), moved_from, moved_to)
        start = index << (summary.chain + k)
        group[f"level_{level}"][tuple(slice(int(a), int(a) + n) for a, n in zip(start, values.shape))] = values
    if isinstance(summary.beta_star, str):
        Path(summary.beta_star).unlink()


def write_top_nodes(store, top_values, k0, moved_from, moved_to) -> None:
    """The nodes above the chunks (``{(level, index): beta*}``) into the node table."""
    import zarr

    group = zarr.open_group(store, mode="r+")
    for level in range(k0):
        array = group[f"level_{level}"]
        values = np.full(array.shape, np.inf)
        for (k, node), value in top_values.items():
            if k == level:
                values[node] = value
        array[...] = join_ties(values, moved_from, moved_to)
