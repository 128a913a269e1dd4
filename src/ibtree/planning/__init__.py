"""Planning on a grid and on an abstraction of it.

:mod:`ibtree.planning.grid` is the full-resolution grid (traversable cells, the MovingAI move
rules); :mod:`ibtree.planning.engine` the query engine built once per (map, abstraction),
:class:`Planner` (compiled jump point search with landmarks, :mod:`ibtree.planning.search_kernels`);
:mod:`ibtree.planning.planner` the agent's planner on the leaves and their corridor,
:class:`CorridorPlanner` and :func:`plan`.
"""

from ..lazy import lazy_exports

_EXPORTS = {
    ".engine": ("Planner",),
    ".grid": ("GridGraph", "traversable_cells"),
    ".planner": ("CorridorPlanner", "PlanResult", "plan"),
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

__all__ = ["CorridorPlanner", "GridGraph", "PlanResult", "Planner", "plan", "traversable_cells"]
