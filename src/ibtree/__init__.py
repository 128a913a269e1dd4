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

from .core.abstraction import Abstraction
from .core.budget import BudgetResult, best_tree
from .core.levels import Levels, compute_levels
from .core.path import BetaPath, beta_path
from .core.problem import Problem, gaussian_prior, uniform_prior
from .core.search import greedy_search, q_tree_search
from .errors import InputError
from .export.abstraction_format import load, save
from .export.image import render_image
from .export.path_format import load_path
from .io.frame import Frame
from .io.scenarios import ScenarioSet, read_scenarios
from .live.abstraction import LiveAbstraction
from .planning.engine import Planner
from .planning.grid import GridGraph, traversable_cells
from .planning.planner import PlanResult, plan
from .report.demo import default_map
from .report.sweep import Sweep, log_beta_grid, sweep_betas, write_sweep_csv
from .scale.solve import ChunkedSolution, solve_chunked

__version__ = "0.1.0"

__all__ = [
    "Abstraction",
    "BetaPath",
    "BudgetResult",
    "ChunkedSolution",
    "Frame",
    "GridGraph",
    "InputError",
    "Levels",
    "LiveAbstraction",
    "PlanResult",
    "Planner",
    "Problem",
    "ScenarioSet",
    "Sweep",
    "beta_path",
    "best_tree",
    "compute_levels",
    "default_map",
    "gaussian_prior",
    "greedy_search",
    "load",
    "load_path",
    "log_beta_grid",
    "plan",
    "q_tree_search",
    "read_scenarios",
    "render_image",
    "save",
    "solve_chunked",
    "sweep_betas",
    "traversable_cells",
    "uniform_prior",
    "write_sweep_csv",
]
