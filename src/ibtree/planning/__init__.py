"""Planning on a grid and on an abstraction of it.

:mod:`ibtree.planning.grid` is the full-resolution grid (traversable cells, the MovingAI move
rules); :mod:`ibtree.planning.engine` the query engine built once per (map, abstraction),
:class:`Planner` (compiled jump point search with landmarks, :mod:`ibtree.planning.search_kernels`);
:mod:`ibtree.planning.planner` the agent's planner on the leaves and their corridor,
:class:`CorridorPlanner` and :func:`plan`.
"""

from .engine import Planner
from .grid import GridGraph, traversable_cells
from .planner import CorridorPlanner, PlanResult, plan

__all__ = ["CorridorPlanner", "GridGraph", "PlanResult", "Planner", "plan", "traversable_cells"]
