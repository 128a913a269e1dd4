"""Planning on an abstraction: the leaf graph searched, the path refined on the full grid.

:mod:`ibtree.planning.grid` is the full-resolution grid (traversable cells, the MovingAI move
rules); :mod:`ibtree.planning.planner` the planner built once per (map, abstraction).
"""

from .grid import GridGraph, traversable_cells
from .planner import Planner, PlanResult, plan

__all__ = ["GridGraph", "PlanResult", "Planner", "plan", "traversable_cells"]
