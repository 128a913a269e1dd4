"""Maps past memory: Q-tree search and Greedy chunk by chunk, serially or on Dask.

:mod:`~ibtree.scale.chunks` solves one chunk, :mod:`~ibtree.scale.schedule` runs them,
:mod:`~ibtree.scale.sinks` takes the leaves as they come and :mod:`~ibtree.scale.solve`
puts it together (:func:`solve_chunked`); :mod:`~ibtree.scale.path` gives the exact beta-path
(:func:`path_chunked`); :mod:`~ibtree.scale.writers` streams GeoJSON and ROS maps and
:mod:`~ibtree.scale.priors` gives a Gaussian prior to a map read box by box.
"""

from ..lazy import lazy_exports

_EXPORTS = {
    ".chunks": ("ChunkSummary", "default_chunk_side"),
    ".path": ("ChunkedPath", "path_chunked", "write_path_curve"),
    ".path_nodes": ("NodeTableWriter",),
    ".priors": ("GaussianPriorSource",),
    ".schedule": ("SCHEDULERS", "connect_scheduler"),
    ".sinks": ("LeafCollector", "PreviewImage", "ZarrLeafWriter"),
    ".solve": ("ChunkedSolution", "chunked_document", "solve_chunked", "write_chunked_document"),
    ".writers": ("GeoJsonWriter", "RosMapWriter"),
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

__all__ = [
    "SCHEDULERS",
    "ChunkSummary",
    "ChunkedPath",
    "ChunkedSolution",
    "GaussianPriorSource",
    "GeoJsonWriter",
    "LeafCollector",
    "NodeTableWriter",
    "PreviewImage",
    "RosMapWriter",
    "ZarrLeafWriter",
    "chunked_document",
    "connect_scheduler",
    "default_chunk_side",
    "path_chunked",
    "solve_chunked",
    "write_chunked_document",
    "write_path_curve",
]
