"""ibtree: information-theoretic multi-resolution abstractions of grid maps.

Implements "Q-Search Trees: An Information-Theoretic Approach Towards Hierarchical
Abstractions for Agents with Computational Limitations" (Larsson, Maity, Tsiotras): a pruned
quadtree (octree) of a grid is chosen to maximise ``I(T;Y) - I(T;X) / beta``. All measures
are in bits.

>>> import ibtree
>>> problem = ibtree.Problem.from_occupancy([[0.0, 0.0], [0.0, 1.0]])
>>> ibtree.q_tree_search(problem, float("inf")).n_leaves
4
"""

from .abstraction import Abstraction
from .budget import BudgetResult, best_tree
from .chunked import ChunkedSolution, solve_chunked
from .errors import InputError
from .frame import Frame
from .levels import Levels, compute_levels
from .path import BetaPath, beta_path
from .problem import Problem, gaussian_prior, uniform_prior
from .search import greedy_search, q_tree_search
from .storage import load
from .sweep import Sweep, default_map, log_beta_grid, sweep_betas, write_sweep_csv

# Planning on an abstraction (issue 8).
from .plan import GridGraph, Planner, PlanResult, plan, traversable_cells
from .scenarios import ScenarioSet, read_scenarios

__version__ = "0.1.0"

__all__ = [
    "Abstraction",
    "BetaPath",
    "Frame",
    "BudgetResult",
    "ChunkedSolution",
    "InputError",
    "Levels",
    "Problem",
    "Sweep",
    "beta_path",
    "best_tree",
    "compute_levels",
    "default_map",
    "gaussian_prior",
    "greedy_search",
    "load",
    "log_beta_grid",
    "q_tree_search",
    "solve_chunked",
    "sweep_betas",
    "uniform_prior",
    "write_sweep_csv",
    # planning (issue 8)
    "GridGraph",
    "PlanResult",
    "Planner",
    "ScenarioSet",
    "plan",
    "read_scenarios",
    "traversable_cells",
]
