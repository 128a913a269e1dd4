"""Live maps: the optimal abstraction kept up to date as the map changes.

:class:`LiveAbstraction` updates the tree of a map exactly (the tree of a fresh Q-tree
search after every update) at the cost of the changed cells' ancestors and the changed part
of the tree. :mod:`ibtree.live.grids` gives ROS occupancy grids and their updates that
meaning (:class:`LiveGrid`, :func:`solve_grid`); :func:`explore` simulates a robot that maps
a world as it drives through it.
"""

from .abstraction import LiveAbstraction
from .budget import beta_for_leaves
from .explore import ExplorationMessage, explore
from .grids import GridOutput, LiveGrid, abstraction_values, grid_problem_arrays, leaf_outlines, solve_grid
from .nodes import LeafChanges

__all__ = [
    "ExplorationMessage",
    "GridOutput",
    "LeafChanges",
    "LiveAbstraction",
    "LiveGrid",
    "abstraction_values",
    "beta_for_leaves",
    "explore",
    "grid_problem_arrays",
    "leaf_outlines",
    "solve_grid",
]
