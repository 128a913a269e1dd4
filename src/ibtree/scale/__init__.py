"""Maps past memory: Q-tree search and Greedy chunk by chunk, serially or on Dask.

:mod:`~ibtree.scale.chunks` solves one chunk, :mod:`~ibtree.scale.schedule` runs them,
:mod:`~ibtree.scale.sinks` takes the leaves as they come and :mod:`~ibtree.scale.solve`
puts it together (:func:`solve_chunked`); :mod:`~ibtree.scale.path` gives the exact beta-path
(:func:`path_chunked`); :mod:`~ibtree.scale.writers` streams GeoJSON and ROS maps and
:mod:`~ibtree.scale.priors` gives a Gaussian prior to a map read box by box.
"""

from .chunks import ChunkSummary, default_chunk_side
from .path import ChunkedPath, path_chunked, write_path_curve
from .path_nodes import NodeTableWriter
from .priors import GaussianPriorSource
from .schedule import SCHEDULERS, connect_scheduler
from .sinks import LeafCollector, PreviewImage, ZarrLeafWriter
from .solve import ChunkedSolution, chunked_document, solve_chunked, write_chunked_document
from .writers import GeoJsonWriter, RosMapWriter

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
