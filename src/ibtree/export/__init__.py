"""Results out, all or nothing: ibtree's own formats (written and read back), GeoJSON, ROS
maps and pictures.

:mod:`~ibtree.export.staging` stages every file; :mod:`~ibtree.export.abstraction_format`
(``ibtree.abstraction/1``), :mod:`~ibtree.export.path_format` (``ibtree.path/1``) and
:mod:`~ibtree.export.plan_format` (``ibtree.plan/1``) are ibtree's formats, each read and
written in one module; :mod:`~ibtree.export.geojson`, :mod:`~ibtree.export.rosmap` and
:mod:`~ibtree.export.image` write for other tools.

Unknown is not zero weight: every writer writes the cells the input did not know
(:attr:`~ibtree.Abstraction.known` False) as unknown, cell by cell, and never a known cell as
unknown, whatever its weight p(x).
"""

from ..lazy import lazy_exports

# No names of its own: its submodules stay reachable as attributes (ibtree.export.NAME) unimported.
__getattr__, __dir__ = lazy_exports(__name__, {})
